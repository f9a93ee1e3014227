//! Enumerations with one spelling per value, declared once: every value (`ALL`, `COUNT`), its
//! name (`name`, `from_name`, `Display`) and, for the ones that cross a wire as a byte, a
//! strict `TryFrom<u8>` — an unknown byte is an [`UnknownByte`] error for the receiver to
//! count and report, never a silent default. Configuration options, command-line values and
//! wire enums all come from [`named_enum!`], so a spelling is written in exactly one place.

/// An enumeration whose every value has one name.
pub trait Named: Copy + Eq + 'static {
    /// What a value names, for messages ("flight mode").
    const WHAT: &'static str;
    /// Every value, in declaration order.
    fn all() -> &'static [Self];
    /// The value's one spelling.
    fn name(self) -> &'static str;

    /// The value spelt `name`.
    fn from_name(name: &str) -> Option<Self> {
        Self::all().iter().copied().find(|v| v.name() == name)
    }

    /// Every spelling, quoted, for an error message: `"a", "b" or "c"`.
    fn expected() -> String {
        let names: Vec<String> = Self::all()
            .iter()
            .map(|v| format!("{:?}", v.name()))
            .collect();
        match names.split_last() {
            None => String::new(),
            Some((last, [])) => last.clone(),
            Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        }
    }

    /// Parses `name`, or says what it should have been: `"magic" is not a valid colour
    /// (expected "red" or "green")` (a command-line value parser).
    fn parse_name(name: &str) -> Result<Self, String> {
        Self::from_name(name).ok_or_else(|| {
            format!(
                "{name:?} is not a valid {} (expected {})",
                Self::WHAT,
                Self::expected()
            )
        })
    }
}

/// A wire byte that names no value of an enumeration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownByte {
    /// What the byte should have named ("flight mode").
    pub what: &'static str,
    /// The byte received.
    pub byte: u8,
}

impl core::fmt::Display for UnknownByte {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{} is not a {} on the wire", self.byte, self.what)
    }
}

impl std::error::Error for UnknownByte {}

/// `()` for each token it is given: counts the variants of [`named_enum!`].
#[doc(hidden)]
#[macro_export]
macro_rules! __named_unit {
    ($t:tt) => {
        ()
    };
}

/// Declares an enumeration with one spelling per value (see the module documentation).
///
/// ```
/// rtflight_laws::named_enum! {
///     /// A colour.
///     #[derive(Debug)]
///     pub enum Colour: "colour" as u8 {
///         /// Red.
///         Red = 0 => "red",
///         /// Green.
///         Green = 1 => "green",
///     }
/// }
/// use rtflight_laws::named::Named;
/// assert_eq!(Colour::from_name("green"), Some(Colour::Green));
/// assert_eq!(Colour::try_from(1), Ok(Colour::Green));
/// assert!(Colour::try_from(2).is_err());
/// assert_eq!(Colour::expected(), "\"red\" or \"green\"");
/// ```
///
/// Without `as u8` the enumeration gets no wire decoding (configuration and command-line
/// options).
#[macro_export]
macro_rules! named_enum {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident : $what:literal as u8 {
            $( $(#[$vmeta:meta])* $variant:ident = $disc:literal => $text:literal ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, PartialEq, Eq)]
        #[repr(u8)]
        $vis enum $name {
            $( $(#[$vmeta])* $variant = $disc, )+
        }

        $crate::named_enum!(@impl $name, $what, $($variant => $text),+);

        impl ::core::convert::From<$name> for u8 {
            fn from(value: $name) -> u8 {
                value as u8
            }
        }

        impl ::core::convert::TryFrom<u8> for $name {
            type Error = $crate::named::UnknownByte;
            fn try_from(byte: u8) -> ::core::result::Result<Self, Self::Error> {
                $( if byte == $disc { return Ok(Self::$variant); } )+
                Err($crate::named::UnknownByte { what: $what, byte })
            }
        }
    };
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident : $what:literal {
            $( $(#[$vmeta:meta])* $variant:ident => $text:literal ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, PartialEq, Eq)]
        $vis enum $name {
            $( $(#[$vmeta])* $variant, )+
        }

        $crate::named_enum!(@impl $name, $what, $($variant => $text),+);
    };
    (@impl $name:ident, $what:literal, $($variant:ident => $text:literal),+) => {
        impl $name {
            /// How many values there are.
            pub const COUNT: usize = <[()]>::len(&[$($crate::__named_unit!($variant)),+]);
            /// Every value, in declaration order.
            pub const ALL: [Self; Self::COUNT] = [$(Self::$variant),+];

            /// The value's one spelling.
            pub const fn name(self) -> &'static str {
                match self {
                    $(Self::$variant => $text,)+
                }
            }

            /// The value spelt `name`.
            pub fn from_name(name: &str) -> Option<Self> {
                Self::ALL.into_iter().find(|v| v.name() == name)
            }
        }

        impl $crate::named::Named for $name {
            const WHAT: &'static str = $what;
            fn all() -> &'static [Self] {
                &Self::ALL
            }
            fn name(self) -> &'static str {
                $name::name(self)
            }
        }

        impl ::core::fmt::Display for $name {
            fn fmt(&self, f: &mut ::core::fmt::Formatter<'_>) -> ::core::fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::unwrap_used,
        reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
    )]
    use super::{Named, UnknownByte};

    crate::named_enum! {
        /// A test enumeration with a gap in its bytes.
        #[derive(Debug, Default)]
        enum Gappy: "gappy thing" as u8 {
            /// Zero.
            #[default]
            Zero = 0 => "zero",
            /// Two.
            Two = 2 => "two",
            /// Three.
            Three = 3 => "three-ish",
        }
    }

    crate::named_enum! {
        /// An option without a wire form.
        #[derive(Debug)]
        enum Choice: "choice" {
            /// One.
            Only => "only",
        }
    }

    #[test]
    fn every_value_round_trips_through_its_name_and_its_byte() {
        assert_eq!(Gappy::COUNT, 3);
        for v in Gappy::ALL {
            assert_eq!(Gappy::from_name(v.name()), Some(v));
            assert_eq!(Gappy::try_from(v as u8), Ok(v));
            assert_eq!(v.to_string(), v.name());
        }
        assert_eq!(Choice::ALL, [Choice::Only]);
        assert_eq!(Choice::from_name("only"), Some(Choice::Only));
    }

    #[test]
    fn an_unknown_byte_is_an_error_that_names_the_byte_never_a_default() {
        for byte in [1u8, 4, 255] {
            let e = Gappy::try_from(byte).unwrap_err();
            assert_eq!(
                e,
                UnknownByte {
                    what: "gappy thing",
                    byte
                }
            );
            assert_eq!(
                e.to_string(),
                format!("{byte} is not a gappy thing on the wire")
            );
        }
    }

    #[test]
    fn an_unknown_name_says_every_spelling() {
        assert_eq!(Gappy::expected(), "\"zero\", \"two\" or \"three-ish\"");
        assert_eq!(Choice::expected(), "\"only\"");
        assert_eq!(
            Gappy::parse_name("four").unwrap_err(),
            "\"four\" is not a valid gappy thing (expected \"zero\", \"two\" or \"three-ish\")"
        );
        assert_eq!(Gappy::parse_name("two"), Ok(Gappy::Two));
        assert_eq!(Gappy::from_name("Two"), None, "names are exact");
    }
}
