//! Serde for arrays longer than the 32 elements serde supports itself, for
//! `#[serde(with = "crate::serde_array")]` on a `[T; N]` field.
//!
//! The array is a tuple of exactly `N` elements (what serde does for short arrays, and what
//! postcard encodes without a length prefix). Neither direction allocates: deserialisation
//! fills a `[T; N]` on the stack from the sequence and fails if it holds fewer or more than
//! `N` elements.

use core::fmt;
use core::marker::PhantomData;

use serde::de::{self, Deserialize, Deserializer, IgnoredAny, SeqAccess, Visitor};
use serde::ser::{Serialize, SerializeTuple, Serializer};

/// Serialises `array` as a tuple of its `N` elements.
pub(crate) fn serialize<S, T, const N: usize>(
    array: &[T; N],
    serializer: S,
) -> Result<S::Ok, S::Error>
where
    S: Serializer,
    T: Serialize,
{
    let mut tuple = serializer.serialize_tuple(N)?;
    for element in array {
        tuple.serialize_element(element)?;
    }
    tuple.end()
}

/// Deserialises a tuple of exactly `N` elements into a `[T; N]`.
pub(crate) fn deserialize<'de, D, T, const N: usize>(deserializer: D) -> Result<[T; N], D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de> + Copy,
{
    deserializer.deserialize_tuple(N, ArrayVisitor(PhantomData))
}

struct ArrayVisitor<T, const N: usize>(PhantomData<T>);

impl<'de, T, const N: usize> Visitor<'de> for ArrayVisitor<T, N>
where
    T: Deserialize<'de> + Copy,
{
    type Value = [T; N];

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "an array of {N} elements")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[T; N], A::Error> {
        let Some(first) = seq.next_element::<T>()? else {
            // Only an empty array may come from an empty sequence.
            return <[T; N]>::try_from(&[][..]).map_err(|_| de::Error::invalid_length(0, &self));
        };
        let mut array = [first; N];
        for (i, slot) in array.iter_mut().enumerate().skip(1) {
            *slot = seq
                .next_element()?
                .ok_or_else(|| de::Error::invalid_length(i, &self))?;
        }
        if seq.next_element::<IgnoredAny>()?.is_some() {
            return Err(de::Error::invalid_length(N + 1, &self));
        }
        Ok(array)
    }
}
