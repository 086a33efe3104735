//! Counts and indices of the fixed-size stores, read back from a snapshot only when they fit
//! the store: a damaged or crafted snapshot whose CRC matches (a CRC is not a signature) would
//! otherwise index past an array and panic where the core promises an error.

use serde::de::{Deserialize, Deserializer, Error};

/// A count of at most `MAX` (`deserialize_with = "crate::bounded::at_most::<MAX, _>"`).
pub(crate) fn at_most<'de, const MAX: usize, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    let v = usize::deserialize(d)?;
    if v > MAX {
        return Err(D::Error::custom(format_args!("a count of {v} in a store of {MAX}")));
    }
    Ok(v)
}
