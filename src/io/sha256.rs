//! SHA-256 (FIPS 180-4) of input files, for the result's provenance: a
//! small own implementation (no dependency), checked against the standard's
//! test vectors.
//!
//! Two compression functions: the x86-64 SHA extensions (SHA-NI, chosen at
//! run time when the CPU has them) and a portable scalar one (every other
//! CPU, and under valgrind, whose CPU model has no SHA-NI and which cannot
//! execute its instructions). Both are tested against the NIST vectors and
//! against each other; `benches/sha256.rs` measures both.

const K: [u32; 64] = [
    0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5, 0xd807aa98, 0x12835b01, 0x243185be,
    0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174, 0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa,
    0x5cb0a9dc, 0x76f988da, 0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967, 0x27b70a85,
    0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85, 0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3,
    0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070, 0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f,
    0x682e6ff3, 0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2,
];

const H0: [u32; 8] = [0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a, 0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19];

/// Which compression function computes a digest.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Engine {
    /// Portable code (any CPU).
    Scalar,
    /// The x86-64 SHA extensions (`sha256rnds2`, `sha256msg1/2`).
    ShaNi,
}

impl Engine {
    /// The fastest engine this CPU runs.
    pub fn best() -> Engine {
        if Engine::ShaNi.available() {
            Engine::ShaNi
        } else {
            Engine::Scalar
        }
    }

    /// Whether this CPU runs the engine (std caches the CPUID answer).
    pub fn available(self) -> bool {
        match self {
            Engine::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            Engine::ShaNi => {
                std::arch::is_x86_feature_detected!("sha")
                    && std::arch::is_x86_feature_detected!("sse2")
                    && std::arch::is_x86_feature_detected!("ssse3")
                    && std::arch::is_x86_feature_detected!("sse4.1")
            }
            #[cfg(not(target_arch = "x86_64"))]
            Engine::ShaNi => false,
        }
    }

    /// Compresses whole 64-byte blocks into `h`. Only called when available.
    fn compress(self, h: &mut [u32; 8], blocks: &[u8]) {
        debug_assert_eq!(blocks.len() % 64, 0);
        match self {
            Engine::Scalar => compress_scalar(h, blocks),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `available()` (checked by every caller) said the CPU has
            // SHA, SSE2, SSSE3 and SSE4.1.
            Engine::ShaNi => unsafe { shani::compress(h, blocks) },
            #[cfg(not(target_arch = "x86_64"))]
            Engine::ShaNi => unreachable!("SHA-NI on a CPU without it"),
        }
    }
}

/// Σ0, Σ1, σ0, σ1 of FIPS 180-4 §4.1.2. Σ as nested rotations (three
/// rotations and two xors, one register: fewer moves than three separate
/// rotations of the same word on x86-64 without BMI2).
#[inline(always)]
fn big_s0(a: u32) -> u32 {
    (a ^ (a ^ a.rotate_right(9)).rotate_right(11)).rotate_right(2)
}
#[inline(always)]
fn big_s1(e: u32) -> u32 {
    (e ^ (e ^ e.rotate_right(14)).rotate_right(5)).rotate_right(6)
}
#[inline(always)]
fn small_s0(x: u32) -> u32 {
    x.rotate_right(7) ^ x.rotate_right(18) ^ (x >> 3)
}
#[inline(always)]
fn small_s1(x: u32) -> u32 {
    x.rotate_right(17) ^ x.rotate_right(19) ^ (x >> 10)
}

/// The portable compression: the message schedule in a 16-word ring, the
/// 64 rounds unrolled with the eight working variables renamed instead of
/// shifted (FIPS 180-4 §6.2.2).
fn compress_scalar(h: &mut [u32; 8], blocks: &[u8]) {
    for b in blocks.chunks_exact(64) {
        let mut w = [0u32; 16];
        for (x, c) in w.iter_mut().zip(b.chunks_exact(4)) {
            *x = u32::from_be_bytes([c[0], c[1], c[2], c[3]]);
        }
        let [mut a, mut bb, mut c, mut d, mut e, mut f, mut g, mut hh] = *h;
        // One round t: `$h` takes T1 + T2 and `$d` takes d + T1; the caller
        // renames the variables for the next round.
        macro_rules! round {
            ($a:ident, $b:ident, $c:ident, $d:ident, $e:ident, $f:ident, $g:ident, $h:ident, $k:expr, $w:expr) => {
                let t1 = $h.wrapping_add(big_s1($e)).wrapping_add($g ^ ($e & ($f ^ $g))).wrapping_add($k).wrapping_add($w);
                let t2 = big_s0($a).wrapping_add(($a & $b) ^ ($c & ($a ^ $b)));
                $d = $d.wrapping_add(t1);
                $h = t1.wrapping_add(t2);
            };
        }
        // W[t] from the ring, updated first from round 16 on (`$t` is a constant).
        macro_rules! wt {
            ($t:expr) => {{
                let i = ($t) & 15;
                if $t >= 16 {
                    w[i] =
                        w[i].wrapping_add(small_s0(w[(i + 1) & 15])).wrapping_add(w[(i + 9) & 15]).wrapping_add(small_s1(w[(i + 14) & 15]));
                }
                w[i]
            }};
        }
        // Eight rounds from round `$t` (a multiple of 8).
        macro_rules! eight {
            ($t:expr) => {
                round!(a, bb, c, d, e, f, g, hh, K[$t], wt!($t));
                round!(hh, a, bb, c, d, e, f, g, K[$t + 1], wt!($t + 1));
                round!(g, hh, a, bb, c, d, e, f, K[$t + 2], wt!($t + 2));
                round!(f, g, hh, a, bb, c, d, e, K[$t + 3], wt!($t + 3));
                round!(e, f, g, hh, a, bb, c, d, K[$t + 4], wt!($t + 4));
                round!(d, e, f, g, hh, a, bb, c, K[$t + 5], wt!($t + 5));
                round!(c, d, e, f, g, hh, a, bb, K[$t + 6], wt!($t + 6));
                round!(bb, c, d, e, f, g, hh, a, K[$t + 7], wt!($t + 7));
            };
        }
        eight!(0);
        eight!(8);
        eight!(16);
        eight!(24);
        eight!(32);
        eight!(40);
        eight!(48);
        eight!(56);
        for (x, y) in h.iter_mut().zip([a, bb, c, d, e, f, g, hh]) {
            *x = x.wrapping_add(y);
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod shani {
    use super::K;
    use std::arch::x86_64::*;

    /// The SHA-NI compression (Intel's "Intel SHA Extensions" paper, 2013):
    /// the state as ABEF / CDGH lanes, two rounds per `sha256rnds2`, the
    /// schedule by `sha256msg1` / `sha256msg2`.
    ///
    /// # Safety
    /// The CPU must have SHA, SSE2, SSSE3 and SSE4.1; `blocks.len()` a multiple of 64.
    #[target_feature(enable = "sha,sse2,ssse3,sse4.1")]
    pub(super) unsafe fn compress(h: &mut [u32; 8], blocks: &[u8]) {
        // Byte order: each 32-bit word big-endian.
        let bswap = _mm_set_epi64x(0x0c0d_0e0f_0809_0a0b, 0x0405_0607_0001_0203);
        let p = h.as_ptr() as *const __m128i;
        let dcba = _mm_loadu_si128(p);
        let efgh = _mm_loadu_si128(p.add(1));
        let cdab = _mm_shuffle_epi32(dcba, 0xB1);
        let efgh = _mm_shuffle_epi32(efgh, 0x1B);
        let mut abef = _mm_alignr_epi8(cdab, efgh, 8);
        let mut cdgh = _mm_blend_epi16(efgh, cdab, 0xF0);
        let k = K.as_ptr() as *const __m128i;
        for b in blocks.chunks_exact(64) {
            let (abef0, cdgh0) = (abef, cdgh);
            let m = b.as_ptr() as *const __m128i;
            let mut w0 = _mm_shuffle_epi8(_mm_loadu_si128(m), bswap);
            let mut w1 = _mm_shuffle_epi8(_mm_loadu_si128(m.add(1)), bswap);
            let mut w2 = _mm_shuffle_epi8(_mm_loadu_si128(m.add(2)), bswap);
            let mut w3 = _mm_shuffle_epi8(_mm_loadu_si128(m.add(3)), bswap);
            let mut w4;
            // Four rounds with words `$w` (W[4i..4i+4]) and K[4i..4i+4].
            macro_rules! rounds4 {
                ($w:expr, $i:expr) => {
                    let t = _mm_add_epi32($w, _mm_loadu_si128(k.add($i)));
                    cdgh = _mm_sha256rnds2_epu32(cdgh, abef, t);
                    abef = _mm_sha256rnds2_epu32(abef, cdgh, _mm_shuffle_epi32(t, 0x0E));
                };
            }
            // W[4i..4i+4] from the previous sixteen words, then its rounds.
            macro_rules! schedule4 {
                ($w0:ident, $w1:ident, $w2:ident, $w3:ident, $w4:ident, $i:expr) => {
                    $w4 = _mm_sha256msg2_epu32(_mm_add_epi32(_mm_sha256msg1_epu32($w0, $w1), _mm_alignr_epi8($w3, $w2, 4)), $w3);
                    rounds4!($w4, $i);
                };
            }
            rounds4!(w0, 0);
            rounds4!(w1, 1);
            rounds4!(w2, 2);
            rounds4!(w3, 3);
            schedule4!(w0, w1, w2, w3, w4, 4);
            schedule4!(w1, w2, w3, w4, w0, 5);
            schedule4!(w2, w3, w4, w0, w1, 6);
            schedule4!(w3, w4, w0, w1, w2, 7);
            schedule4!(w4, w0, w1, w2, w3, 8);
            schedule4!(w0, w1, w2, w3, w4, 9);
            schedule4!(w1, w2, w3, w4, w0, 10);
            schedule4!(w2, w3, w4, w0, w1, 11);
            schedule4!(w3, w4, w0, w1, w2, 12);
            schedule4!(w4, w0, w1, w2, w3, 13);
            schedule4!(w0, w1, w2, w3, w4, 14);
            schedule4!(w1, w2, w3, w4, w0, 15);
            abef = _mm_add_epi32(abef, abef0);
            cdgh = _mm_add_epi32(cdgh, cdgh0);
        }
        let feba = _mm_shuffle_epi32(abef, 0x1B);
        let dchg = _mm_shuffle_epi32(cdgh, 0xB1);
        let q = h.as_mut_ptr() as *mut __m128i;
        _mm_storeu_si128(q, _mm_blend_epi16(feba, dchg, 0xF0));
        _mm_storeu_si128(q.add(1), _mm_alignr_epi8(dchg, feba, 8));
    }
}

/// SHA-256 of `data` by `engine` (None when this CPU does not run it).
pub fn sha256_with(engine: Engine, data: &[u8]) -> Option<[u8; 32]> {
    if !engine.available() {
        return None;
    }
    let mut h = H0;
    let whole = data.len() - data.len() % 64;
    engine.compress(&mut h, &data[..whole]);
    // Padding: 0x80, zeros, the bit length (one block, or two when fewer
    // than 9 bytes are left in the first).
    let rest = &data[whole..];
    let mut tail = [0u8; 128];
    tail[..rest.len()].copy_from_slice(rest);
    tail[rest.len()] = 0x80;
    let n = if rest.len() < 56 { 64 } else { 128 };
    tail[n - 8..n].copy_from_slice(&(data.len() as u64).wrapping_mul(8).to_be_bytes());
    engine.compress(&mut h, &tail[..n]);
    let mut out = [0u8; 32];
    for (o, x) in out.chunks_exact_mut(4).zip(h) {
        o.copy_from_slice(&x.to_be_bytes());
    }
    Some(out)
}

/// SHA-256 of `data`, by the fastest engine this CPU runs.
pub fn sha256(data: &[u8]) -> [u8; 32] {
    sha256_with(Engine::best(), data).expect("the best engine is available")
}

/// Lower-case hex of a digest.
pub fn hex(d: &[u8; 32]) -> String {
    const DIGITS: &[u8; 16] = b"0123456789abcdef";
    let mut s = String::with_capacity(64);
    for b in d {
        s.push(DIGITS[(b >> 4) as usize] as char);
        s.push(DIGITS[(b & 15) as usize] as char);
    }
    s
}

/// SHA-256 of `data`, lower-case hex.
pub fn sha256_hex(data: &[u8]) -> String {
    hex(&sha256(data))
}

#[cfg(test)]
mod tests {
    use super::{hex, sha256_hex, sha256_with, Engine};

    /// FIPS 180-4 / NIST CSHA examples: "", "abc", the 448-bit message, and
    /// a million 'a'; then 55, 56 and 64 bytes, the padding's edge cases
    /// (one block, two blocks, a whole padding block). Every engine this CPU
    /// runs (the test says which it could not).
    #[test]
    fn nist_vectors() {
        let cases: [(&[u8], &str); 7] = [
            (b"", "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"),
            (b"abc", "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"),
            (
                b"abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq",
                "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1",
            ),
            (&[b'a'; 1_000_000], "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0"),
            (&[b'a'; 55], "9f4390f8d30c2dd92ec9f095b65e2b9ae9b0a925a5258e241c9f1e910f734318"),
            (&[b'a'; 56], "b35439a4ac6f0948b6d6f9e3c6af0f5f590ce20f1bde7090ef7970686ec6738a"),
            (&[b'a'; 64], "ffe054fe7ae0cb6dc65c3af9b61d5209f439851db43d0ba5997337df154668eb"),
        ];
        for engine in [Engine::Scalar, Engine::ShaNi] {
            if !engine.available() {
                println!("{engine:?}: not on this CPU, not tested");
                continue;
            }
            for (msg, want) in cases {
                assert_eq!(hex(&sha256_with(engine, msg).unwrap()), want, "{engine:?}, {} bytes", msg.len());
            }
        }
        assert_eq!(sha256_hex(b"abc"), cases[1].1);
    }

    /// SHA-NI against the scalar engine on pseudo-random data of every
    /// length 0..300 (every padding case, one to six blocks) and a few
    /// lengths in the megabytes (runs of many blocks).
    #[test]
    fn engines_agree() {
        if !Engine::ShaNi.available() {
            println!("SHA-NI not on this CPU: nothing to compare");
            return;
        }
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let data: Vec<u8> = (0..3_000_017)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 32) as u8
            })
            .collect();
        let lens = (0..300).chain([1 << 20, 2_000_003, 3_000_017]);
        for n in lens {
            for start in [0, 1] {
                let m = &data[start..start + n.min(data.len() - 1)];
                assert_eq!(sha256_with(Engine::Scalar, m), sha256_with(Engine::ShaNi, m), "{n} bytes from {start}");
            }
        }
    }
}
