//! Deserialisation stricter than serde's derive, for the `deserialize_with` of the file
//! structs:
//!
//! * a fixed-length array must have exactly its length: serde's `[f64; N]` reads the
//!   first N elements and ignores any more, so `q = [1.0, 1.0, nan]` passed as `[1, 1]`;
//! * a section or inline table must be a table of named keys: a derived struct also reads
//!   a positional array, so `walls = [-2, 8, -4, 4]` passed with a meaning that hangs on
//!   the order of the struct's fields.
//!
//! A refusal is a deserialisation error, which the TOML parser reports with the line and
//! an excerpt showing the key and the value.

use std::fmt;
use std::marker::PhantomData;

use serde::de::value::MapAccessDeserializer;
use serde::de::{self, Deserialize, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};

/// `[f64; N]`, read from an array of exactly N numbers.
struct Exact<const N: usize>([f64; N]);

impl<'de, const N: usize> Deserialize<'de> for Exact<N> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct ExactVisitor<const N: usize>;

        impl<'de, const N: usize> Visitor<'de> for ExactVisitor<N> {
            type Value = Exact<N>;

            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                write!(f, "an array of exactly {N} numbers")
            }

            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Exact<N>, A::Error> {
                let mut out = [0.0; N];
                for (i, x) in out.iter_mut().enumerate() {
                    *x = seq
                        .next_element()?
                        .ok_or_else(|| de::Error::invalid_length(i, &self))?;
                }
                let mut len = N;
                while seq.next_element::<IgnoredAny>()?.is_some() {
                    len += 1;
                }
                if len > N {
                    return Err(de::Error::invalid_length(len, &self));
                }
                Ok(Exact(out))
            }
        }

        d.deserialize_seq(ExactVisitor::<N>)
    }
}

/// A `T` read from a table of named keys only (never from a positional array).
struct Table<T>(T);

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Table<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct TableVisitor<T>(PhantomData<T>);

        impl<'de, T: Deserialize<'de>> Visitor<'de> for TableVisitor<T> {
            type Value = T;

            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a table of named keys (not a positional array)")
            }

            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<T, A::Error> {
                T::deserialize(MapAccessDeserializer::new(map))
            }
        }

        d.deserialize_map(TableVisitor(PhantomData)).map(Table)
    }
}

/// An array of exactly N numbers.
pub(crate) fn exact<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
    Exact::deserialize(d).map(|e| e.0)
}

/// An optional array of exactly N numbers.
pub(crate) fn exact_opt<'de, D: Deserializer<'de>, const N: usize>(
    d: D,
) -> Result<Option<[f64; N]>, D::Error> {
    Option::<Exact<N>>::deserialize(d).map(|o| o.map(|e| e.0))
}

/// A list of arrays of exactly N numbers each.
pub(crate) fn exact_vec<'de, D: Deserializer<'de>, const N: usize>(
    d: D,
) -> Result<Vec<[f64; N]>, D::Error> {
    Vec::<Exact<N>>::deserialize(d).map(|v| v.into_iter().map(|e| e.0).collect())
}

/// An optional list of arrays of exactly N numbers each.
pub(crate) fn exact_vec_opt<'de, D: Deserializer<'de>, const N: usize>(
    d: D,
) -> Result<Option<Vec<[f64; N]>>, D::Error> {
    Option::<Vec<Exact<N>>>::deserialize(d).map(|o| o.map(|v| v.into_iter().map(|e| e.0).collect()))
}

/// A table.
pub(crate) fn table<'de, D: Deserializer<'de>, T: Deserialize<'de>>(d: D) -> Result<T, D::Error> {
    Table::deserialize(d).map(|t| t.0)
}

/// An optional table.
pub(crate) fn table_opt<'de, D: Deserializer<'de>, T: Deserialize<'de>>(
    d: D,
) -> Result<Option<T>, D::Error> {
    Option::<Table<T>>::deserialize(d).map(|o| o.map(|t| t.0))
}

/// An array of tables.
pub(crate) fn table_vec<'de, D: Deserializer<'de>, T: Deserialize<'de>>(
    d: D,
) -> Result<Vec<T>, D::Error> {
    Vec::<Table<T>>::deserialize(d).map(|v| v.into_iter().map(|t| t.0).collect())
}

/// An optional array of tables.
pub(crate) fn table_vec_opt<'de, D: Deserializer<'de>, T: Deserialize<'de>>(
    d: D,
) -> Result<Option<Vec<T>>, D::Error> {
    Option::<Vec<Table<T>>>::deserialize(d).map(|o| o.map(|v| v.into_iter().map(|t| t.0).collect()))
}
