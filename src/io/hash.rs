//! The project's two hashes: SHA-256 of input files for provenance (the
//! `sha2` crate, which picks the CPU's SHA extensions at run time), and a
//! stable 64-bit FNV-1a for identifiers that must not change between Rust
//! releases (std's hasher promises no such thing): a checkpoint's problem
//! fingerprint, an SVG chart's clip-path id.

use sha2::{Digest, Sha256};

/// SHA-256 of `data`, lower-case hex (as `sha256sum` prints it).
pub fn sha256_hex(data: &[u8]) -> String {
    let d = Sha256::digest(data);
    let mut s = String::with_capacity(64);
    for b in d.iter() {
        s.push_str(&format!("{b:02x}"));
    }
    s
}

/// FNV-1a, 64 bits, fed in pieces.
#[derive(Clone, Copy, Debug)]
pub struct Fnv(pub u64);

impl Default for Fnv {
    fn default() -> Fnv {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv {
    pub fn new() -> Fnv {
        Fnv::default()
    }
    pub fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }
    pub fn int(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    /// The hash of `b` alone.
    pub fn of(b: &[u8]) -> u64 {
        let mut h = Fnv::new();
        h.bytes(b);
        h.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// FIPS 180-4's examples and the empty message.
    #[test]
    fn sha256_of_the_standard_vectors() {
        assert_eq!(sha256_hex(b""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
        assert_eq!(sha256_hex(b"abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
        assert_eq!(
            sha256_hex(b"abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1"
        );
    }

    /// FNV-1a's published 64-bit values.
    #[test]
    fn fnv1a_of_known_strings() {
        assert_eq!(Fnv::of(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(Fnv::of(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(Fnv::of(b"foobar"), 0x8594_4171_f739_67e8);
    }
}
