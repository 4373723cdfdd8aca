//! Closed choices: an enum whose variants are named by words (an option's
//! values, a preset's name). [`choice!`](crate::choice!) declares one from
//! one table (variant => its words), so its [`Choice::ALL`], its words and
//! every match over it come from that table: a new variant is listed
//! everywhere by construction, and each exhaustive match elsewhere is a
//! compile error until it handles it. The CLI's parsers are built from the
//! same table (`src/cli/choice_arg.rs`), never a second enum.

use crate::error::{Error, Result};

/// A closed choice: its variants and the words that name each (the first
/// its name, as outputs record it).
pub trait Choice: Copy + Send + Sync + 'static {
    /// Every variant, in declaration order.
    const ALL: &'static [Self];
    /// The option that gives it and its words in a message ("--format",
    /// "axcal, sa or delimited").
    const OPTION: &'static str;
    const USE: &'static str;
    /// The words that name a variant, its name first.
    fn words(self) -> &'static [&'static str];

    fn name(self) -> &'static str {
        self.words()[0]
    }

    /// The variant a word names, else the option's message.
    fn from_word(w: &str) -> Result<Self> {
        Self::ALL
            .iter()
            .copied()
            .find(|c| c.words().contains(&w))
            .ok_or_else(|| Error::Options(format!("{} '{w}': use {}", Self::OPTION, Self::USE)))
    }
}

/// Declares a closed choice from one table:
///
/// ```ignore
/// choice! {
///     /// doc
///     #[derive(Clone, Copy, Debug, PartialEq, Eq)]
///     pub enum Format ("--format", "axcal, sa or delimited") {
///         Axcal => ["axcal"],
///         Sa => ["sa"],
///     }
/// }
/// ```
///
/// gives the enum, `Format::ALL` (every variant, declaration order), the
/// `const fn`s `words` and `name`, `parse` (a word to its variant) and the
/// [`Choice`] impl.
#[macro_export]
macro_rules! choice {
    (
        $(#[$m:meta])*
        $vis:vis enum $name:ident ($option:expr, $use_:expr) {
            $( $(#[$vm:meta])* $var:ident => [$($w:expr),+ $(,)?] ),+ $(,)?
        }
    ) => {
        $(#[$m])*
        $vis enum $name {
            $( $(#[$vm])* $var ),+
        }

        impl $name {
            /// Every variant, in declaration order (from the one table).
            pub const ALL: &'static [$name] = &[$($name::$var),+];

            /// The words that name the variant, its name first.
            pub const fn words(self) -> &'static [&'static str] {
                match self {
                    $( $name::$var => &[$($w),+] ),+
                }
            }

            /// The variant's name (its first word).
            pub const fn name(self) -> &'static str {
                self.words()[0]
            }

            /// The variant one of its words names (exactly), else None.
            pub fn parse(w: &str) -> Option<$name> {
                <$name>::ALL.iter().copied().find(|c| c.words().contains(&w))
            }
        }

        impl $crate::choice::Choice for $name {
            const ALL: &'static [$name] = <$name>::ALL;
            const OPTION: &'static str = $option;
            const USE: &'static str = $use_;
            fn words(self) -> &'static [&'static str] {
                <$name>::words(self)
            }
        }
    };
}
