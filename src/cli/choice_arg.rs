//! The parser of an option whose values are a library [`Choice`]: its
//! possible values (name, then hidden aliases) are the choice's own table
//! (`src/choice.rs`), so the CLI keeps no second enum to map from. Help and
//! the invalid-value error are clap's own, as for a `ValueEnum`.

use axcal::choice::Choice;
use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};

/// `#[arg(value_parser = choice::<T>())]`.
pub fn choice<T: Choice>() -> impl TypedValueParser<Value = T> {
    let values = T::ALL.iter().map(|c| PossibleValue::new(c.name()).aliases(c.words()[1..].iter().copied()));
    // clap has matched the word (ignoring case where the option says so)
    PossibleValuesParser::new(values).map(|w: String| {
        T::ALL.iter().copied().find(|c| c.words().iter().any(|x| x.eq_ignore_ascii_case(&w))).expect("a word clap matched")
    })
}
