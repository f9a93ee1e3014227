//! Declaring parameters once, with PX4's metadata (default, range, unit, meaning), the way
//! PX4's `*_params.c` files do; reading a TOML table against the declaration rejects unknown
//! keys, wrong types and out-of-range values with an error that names the key.

use crate::error::ConfigError;

/// Metadata of one parameter (for `check-config` and documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamInfo {
    /// Name, as in the TOML file (PX4's where PX4 has one).
    pub name: &'static str,
    /// Unit.
    pub unit: &'static str,
    /// Lower bound.
    pub min: f64,
    /// Upper bound.
    pub max: f64,
    /// Meaning.
    pub doc: &'static str,
}

/// Where a value is being read, for error messages.
#[derive(Debug, Clone, Copy)]
pub struct Ctx<'a> {
    /// File name.
    pub file: &'a str,
    /// Section name.
    pub section: &'a str,
}

impl Ctx<'_> {
    /// An error at `[section] key`.
    pub fn error(&self, key: &str, reason: impl Into<String>) -> ConfigError {
        ConfigError::new(self.file, format!("[{}] {}", self.section, key), reason)
    }
}

/// A parameter's value as a number, as parameter protocols and QGroundControl `.params` files
/// carry it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamNumber {
    /// An `f32` or `f64` parameter (MAV_PARAM_TYPE_REAL32).
    Real(f32),
    /// A `u32`, `i32` or `bool` (0/1) parameter (MAV_PARAM_TYPE_INT32).
    Int(i32),
}

impl ParamNumber {
    /// The value as `f64` (exact for both kinds).
    pub fn as_f64(self) -> f64 {
        match self {
            Self::Real(x) => f64::from(x),
            Self::Int(i) => f64::from(i),
        }
    }

    /// MAV_PARAM_TYPE: 9 (REAL32) or 6 (INT32).
    pub fn mav_param_type(self) -> u8 {
        match self {
            Self::Real(_) => 9,
            Self::Int(_) => 6,
        }
    }
}

impl std::fmt::Display for ParamNumber {
    /// The shortest text that reads back as the same value.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Real(x) => write!(f, "{x}"),
            Self::Int(i) => write!(f, "{i}"),
        }
    }
}

/// A type a parameter can have.
pub trait ParamValue: Sized {
    /// Parses `value` for `key`, checking `[min, max]` where it applies.
    fn parse(
        value: &toml::Value,
        ctx: &Ctx<'_>,
        key: &str,
        min: f64,
        max: f64,
    ) -> Result<Self, ConfigError>;

    /// The value as a number; `None` for the types that are not number parameters (`u64`,
    /// `String`) and for a `u32` beyond `i32`.
    fn to_number(&self) -> Option<ParamNumber> {
        None
    }

    /// The TOML value [`parse`](Self::parse) reads for the number `x` (an integer where `x` is
    /// integral, so that integer types accept it and reject anything else with their own
    /// message); `None` for types that cannot be set from a number.
    fn number_value(x: f64) -> Option<toml::Value> {
        let _ = x;
        None
    }

    /// The value as TOML text (floats with the fewest digits that read back the same).
    fn toml_text(&self) -> String;
}

/// A float as TOML text: the shortest digits that read back the same, always with a point or
/// an exponent so TOML reads a float.
fn float_text(text: String) -> String {
    if text.contains(['.', 'e', 'E', 'i', 'N']) {
        text
    } else {
        format!("{text}.0")
    }
}

/// `x` as a TOML integer if it is integral (and fits), else as a float.
fn integral_value(x: f64) -> toml::Value {
    if x.fract() == 0.0 && x.abs() < 9.0e15 {
        toml::Value::Integer(x as i64)
    } else {
        toml::Value::Float(x)
    }
}

fn number(value: &toml::Value, ctx: &Ctx<'_>, key: &str) -> Result<f64, ConfigError> {
    match value {
        toml::Value::Float(f) => Ok(*f),
        toml::Value::Integer(i) => Ok(*i as f64),
        other => Err(ctx.error(key, format!("must be a number, not {}", other.type_str()))),
    }
}

fn in_range(x: f64, ctx: &Ctx<'_>, key: &str, min: f64, max: f64) -> Result<f64, ConfigError> {
    if !x.is_finite() {
        return Err(ctx.error(key, format!("= {x} must be a finite number")));
    }
    if x < min || x > max {
        return Err(ctx.error(key, format!("= {x} is outside [{min}, {max}]")));
    }
    Ok(x)
}

impl ParamValue for f32 {
    fn parse(
        value: &toml::Value,
        ctx: &Ctx<'_>,
        key: &str,
        min: f64,
        max: f64,
    ) -> Result<Self, ConfigError> {
        Ok(in_range(number(value, ctx, key)?, ctx, key, min, max)? as f32)
    }

    fn to_number(&self) -> Option<ParamNumber> {
        Some(ParamNumber::Real(*self))
    }

    fn number_value(x: f64) -> Option<toml::Value> {
        Some(toml::Value::Float(x))
    }

    fn toml_text(&self) -> String {
        float_text(self.to_string())
    }
}

impl ParamValue for f64 {
    fn parse(
        value: &toml::Value,
        ctx: &Ctx<'_>,
        key: &str,
        min: f64,
        max: f64,
    ) -> Result<Self, ConfigError> {
        in_range(number(value, ctx, key)?, ctx, key, min, max)
    }

    fn to_number(&self) -> Option<ParamNumber> {
        Some(ParamNumber::Real(*self as f32))
    }

    fn number_value(x: f64) -> Option<toml::Value> {
        Some(toml::Value::Float(x))
    }

    fn toml_text(&self) -> String {
        float_text(self.to_string())
    }
}

fn integer(
    value: &toml::Value,
    ctx: &Ctx<'_>,
    key: &str,
    min: f64,
    max: f64,
) -> Result<i64, ConfigError> {
    match value {
        toml::Value::Integer(i) => {
            in_range(*i as f64, ctx, key, min, max)?;
            Ok(*i)
        }
        other => Err(ctx.error(key, format!("must be an integer, not {}", other.type_str()))),
    }
}

/// Integer parameters: a TOML integer within `[min, max]` and the type's own range; `u32` and
/// `i32` are number parameters, `u64` (seeds) is not.
macro_rules! integer_param {
    ($($t:ty => $number:literal),*) => {$(
        impl ParamValue for $t {
            fn parse(value: &toml::Value, ctx: &Ctx<'_>, key: &str, min: f64, max: f64) -> Result<Self, ConfigError> {
                let i = integer(value, ctx, key, min.max(<$t>::MIN as f64), max.min(<$t>::MAX as f64))?;
                <$t>::try_from(i).map_err(|_| ctx.error(key, format!("= {i} does not fit")))
            }

            fn to_number(&self) -> Option<ParamNumber> {
                if $number {
                    i32::try_from(*self).ok().map(ParamNumber::Int)
                } else {
                    None
                }
            }

            fn number_value(x: f64) -> Option<toml::Value> {
                $number.then(|| integral_value(x))
            }

            fn toml_text(&self) -> String {
                self.to_string()
            }
        }
    )*};
}

integer_param!(u32 => true, i32 => true, u64 => false);

impl ParamValue for bool {
    fn parse(
        value: &toml::Value,
        ctx: &Ctx<'_>,
        key: &str,
        _: f64,
        _: f64,
    ) -> Result<Self, ConfigError> {
        match value {
            toml::Value::Boolean(b) => Ok(*b),
            // PX4 stores booleans as 0/1 integers; accept those too.
            toml::Value::Integer(0) => Ok(false),
            toml::Value::Integer(1) => Ok(true),
            other => Err(ctx.error(
                key,
                format!("must be true or false (or 0/1), not {}", value_text(other)),
            )),
        }
    }

    fn to_number(&self) -> Option<ParamNumber> {
        Some(ParamNumber::Int(i32::from(*self)))
    }

    fn number_value(x: f64) -> Option<toml::Value> {
        Some(integral_value(x))
    }

    fn toml_text(&self) -> String {
        self.to_string()
    }
}

impl ParamValue for String {
    fn parse(
        value: &toml::Value,
        ctx: &Ctx<'_>,
        key: &str,
        _: f64,
        _: f64,
    ) -> Result<Self, ConfigError> {
        match value {
            toml::Value::String(s) => Ok(s.clone()),
            other => Err(ctx.error(key, format!("must be a string, not {}", other.type_str()))),
        }
    }

    fn toml_text(&self) -> String {
        toml::Value::String(self.clone()).to_string()
    }
}

/// Named options ([`Named`](rtflight_laws::named::Named) enumerations) are strings in the
/// file: their one spelling, or an error that lists every spelling.
macro_rules! named_params {
    ($($t:ty),* $(,)?) => {$(
        impl ParamValue for $t {
            fn parse(value: &toml::Value, ctx: &Ctx<'_>, key: &str, _: f64, _: f64) -> Result<Self, ConfigError> {
                use rtflight_laws::named::Named;
                match value {
                    toml::Value::String(s) => <$t>::from_name(s).ok_or_else(|| {
                        ctx.error(key, format!("= {s:?} is not {}", <$t>::expected()))
                    }),
                    other => Err(ctx.error(key, format!(
                        "must be a string ({}), not {}",
                        <$t>::expected(),
                        other.type_str()
                    ))),
                }
            }

            fn toml_text(&self) -> String {
                toml::Value::String(self.name().to_owned()).to_string()
            }
        }
    )*};
}

named_params!(
    rtflight_laws::stages::position::MissionTrajectory,
    rtflight_laws::control::control_math::AttitudeSetpointConversion,
    crate::options::Airframe,
    crate::options::EscOnTimeout,
    crate::options::Profile,
    crate::options::LogProfile,
    crate::options::OutputBackend,
    crate::options::OutputProtocolKind,
    crate::options::SensorSource,
    crate::options::BoardAutopilot,
    crate::options::GpsSource,
    crate::runtime::RestartPolicy,
    crate::runtime::Standby,
    rtflight_laws::estimation::EstimatorFilter,
);

/// A PX4 enumeration parameter this stack offers only in part: its values by name (a
/// ground station sets PX4's numbers), and for the PX4 values not offered, their name and
/// why, so the refusal says it.
trait Px4Choice: rtflight_laws::named::Named + TryFrom<u8> + Into<u8> {
    /// PX4's values this stack does not offer: (number, name, why).
    const NOT_OFFERED: &'static [(u8, &'static str, &'static str)];
}

fn parse_choice<T: Px4Choice>(
    value: &toml::Value,
    ctx: &Ctx<'_>,
    key: &str,
) -> Result<T, ConfigError> {
    let s = string(value, ctx, key)?;
    T::from_name(s).ok_or_else(|| {
        let why = T::NOT_OFFERED
            .iter()
            .find(|(_, name, _)| *name == s)
            .map_or(String::new(), |(_, _, why)| format!(" ({why})"));
        ctx.error(key, format!("= {s:?} is not {}{why}", T::expected()))
    })
}

/// PX4's numbers, the ones not offered included (so their refusal says why).
fn choice_of_number<T: Px4Choice>(x: f64) -> Option<toml::Value> {
    let name = if x.fract() == 0.0 && (0.0..=255.0).contains(&x) {
        let n = x as u8;
        match T::NOT_OFFERED.iter().find(|(number, _, _)| *number == n) {
            Some((_, name, _)) => name,
            None => T::try_from(n).map_or("unknown", |a| a.name()),
        }
    } else {
        "unknown"
    };
    Some(toml::Value::String(name.to_owned()))
}

macro_rules! px4_choice_param {
    ($($t:ty),*) => {$(
        impl ParamValue for $t {
            fn parse(value: &toml::Value, ctx: &Ctx<'_>, key: &str, _: f64, _: f64) -> Result<Self, ConfigError> {
                parse_choice(value, ctx, key)
            }

            /// A ground station sees PX4's number (INT32).
            fn to_number(&self) -> Option<ParamNumber> {
                Some(ParamNumber::Int(i32::from(u8::from(*self))))
            }

            fn number_value(x: f64) -> Option<toml::Value> {
                choice_of_number::<Self>(x)
            }

            fn toml_text(&self) -> String {
                toml::Value::String(rtflight_laws::named::Named::name(*self).to_owned()).to_string()
            }
        }
    )*};
}

/// COM_OBL_RC_ACT: PX4's RC fallback modes need an RC link, Terminate a termination output.
impl Px4Choice for rtflight_laws::mission::OffboardLossAction {
    const NOT_OFFERED: &'static [(u8, &'static str, &'static str)] = &[
        (0, "position", RC_MODES),
        (1, "altitude", RC_MODES),
        (2, "stabilized", RC_MODES),
        (6, "terminate", TERMINATE),
    ];
}

/// GF_ACTION: Terminate needs a termination output.
impl Px4Choice for rtflight_laws::mission::geofence::GeofenceAction {
    const NOT_OFFERED: &'static [(u8, &'static str, &'static str)] = &[(4, "terminate", TERMINATE)];
}

/// RTL_TYPE: a mission landing pattern (DO_LAND_START) is not supported.
impl Px4Choice for rtflight_laws::mission::geofence::ReturnType {
    const NOT_OFFERED: &'static [(u8, &'static str, &'static str)] = &[(
        2,
        "mission_landing",
        "the mission path to a mission landing pattern: DO_LAND_START is not supported",
    )];
}

/// EKF2_MAG_TYPE: without a magnetometer the heading needs a yaw source rtflight lacks.
impl Px4Choice for rtflight_laws::estimation::ekf::MagFusion {
    const NOT_OFFERED: &'static [(u8, &'static str, &'static str)] =
        &[(5, "none", NO_MAG_YAW), (6, "init", NO_MAG_YAW)];
}

const NO_MAG_YAW: &str = "a heading without the magnetometer needs GPS yaw or PX4's yaw estimator from GPS velocity, which rtflight does not have";
const RC_MODES: &str = "PX4's RC fallback modes: rtflight has no RC link to fly them";
const TERMINATE: &str = "flight termination needs a termination output, e.g. a parachute";

px4_choice_param!(
    rtflight_laws::estimation::ekf::MagFusion,
    rtflight_laws::mission::OffboardLossAction,
    rtflight_laws::mission::geofence::GeofenceAction,
    rtflight_laws::mission::geofence::ReturnType
);

fn string<'a>(value: &'a toml::Value, ctx: &Ctx<'_>, key: &str) -> Result<&'a str, ConfigError> {
    match value {
        toml::Value::String(s) => Ok(s),
        other => Err(ctx.error(key, format!("must be a string, not {}", other.type_str()))),
    }
}

impl ParamValue for crate::Endpoint {
    fn parse(
        value: &toml::Value,
        ctx: &Ctx<'_>,
        key: &str,
        _: f64,
        _: f64,
    ) -> Result<Self, ConfigError> {
        crate::Endpoint::parse(string(value, ctx, key)?).map_err(|e| ctx.error(key, e))
    }

    fn toml_text(&self) -> String {
        toml::Value::String(self.to_string()).to_string()
    }
}

/// An address that may be absent: `""` is none.
impl ParamValue for Option<crate::Endpoint> {
    fn parse(
        value: &toml::Value,
        ctx: &Ctx<'_>,
        key: &str,
        min: f64,
        max: f64,
    ) -> Result<Self, ConfigError> {
        if string(value, ctx, key)?.trim().is_empty() {
            return Ok(None);
        }
        <crate::Endpoint as ParamValue>::parse(value, ctx, key, min, max).map(Some)
    }

    fn toml_text(&self) -> String {
        toml::Value::String(self.as_ref().map_or(String::new(), ToString::to_string)).to_string()
    }
}

/// A comma-separated list of integers in `[min, max]` (output channels, system ids): `""`
/// is the empty list.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct NumberList(pub Vec<u32>);

impl ParamValue for NumberList {
    fn parse(
        value: &toml::Value,
        ctx: &Ctx<'_>,
        key: &str,
        min: f64,
        max: f64,
    ) -> Result<Self, ConfigError> {
        let text = string(value, ctx, key)?;
        text.split(',')
            .map(str::trim)
            .filter(|n| !n.is_empty())
            .map(|n| match n.parse::<u32>() {
                Ok(x) if (min..=max).contains(&f64::from(x)) => Ok(x),
                _ => Err(ctx.error(
                    key,
                    format!("= {text:?}: {n:?} is not a whole number from {min} to {max}"),
                )),
            })
            .collect::<Result<_, _>>()
            .map(NumberList)
    }

    fn toml_text(&self) -> String {
        let text: Vec<String> = self.0.iter().map(u32::to_string).collect();
        toml::Value::String(text.join(",")).to_string()
    }
}

fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => format!("{s:?}"),
        other => other.to_string(),
    }
}

/// Reads the sub-table `name` of `root`, if present; it must be a table.
pub fn sub_table<'a>(
    root: &'a toml::Table,
    name: &str,
    file: &str,
) -> Result<Option<&'a toml::Table>, ConfigError> {
    match root.get(name) {
        None => Ok(None),
        Some(toml::Value::Table(t)) => Ok(Some(t)),
        Some(other) => Err(ConfigError::new(
            file,
            format!("[{name}]"),
            format!("must be a table, not {}", other.type_str()),
        )),
    }
}

/// Declares a parameter section: a struct with PX4-named fields, its defaults, ranges and
/// docs, `read` that parses a TOML table strictly, and the number view of its parameters
/// (`param_numbers`, `set_param_number`) and their TOML text (`param_text`).
#[macro_export]
macro_rules! param_section {
    (
        $(#[$meta:meta])*
        pub struct $name:ident in $section:literal {
            $(
                $(#[doc = $doc:literal])*
                $key:ident : $ty:ty = $default:expr, [$min:expr, $max:expr], $unit:literal;
            )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq)]
        #[allow(non_snake_case, reason = "the keys are PX4 parameter names")]
        pub struct $name {
            $(
                $(#[doc = $doc])*
                pub $key: $ty,
            )*
        }

        impl Default for $name {
            fn default() -> Self {
                Self { $($key: $default,)* }
            }
        }

        impl $name {
            /// The TOML section this struct is read from.
            pub const SECTION: &'static str = $section;
            /// Metadata of every key.
            pub const PARAMS: &'static [$crate::params::ParamInfo] = &[
                $($crate::params::ParamInfo {
                    name: stringify!($key),
                    unit: $unit,
                    min: $min as f64,
                    max: $max as f64,
                    doc: concat!($($doc),*),
                },)*
            ];

            /// Reads the section (absent keys keep their defaults); unknown keys, wrong types and
            /// out-of-range values are errors naming the key.
            pub fn read(table: Option<&toml::Table>, file: &str) -> Result<Self, $crate::error::ConfigError> {
                Self::read_in(table, file, $section, Self::default())
            }

            /// Reads the section over `base` (absent keys keep their values in it); `section`
            /// names it in errors (one declaration serves `[runtime.<role>]` for every role).
            pub fn read_in(
                table: Option<&toml::Table>,
                file: &str,
                section: &str,
                base: Self,
            ) -> Result<Self, $crate::error::ConfigError> {
                let ctx = $crate::params::Ctx { file, section };
                let mut s = base;
                let Some(table) = table else { return Ok(s) };
                for (key, value) in table {
                    match key.as_str() {
                        $(stringify!($key) => {
                            s.$key = <$ty as $crate::params::ParamValue>::parse(value, &ctx, key, $min as f64, $max as f64)?;
                        })*
                        _ => {
                            return Err(ctx.error(key, $crate::params::unknown_key_reason(key, Self::PARAMS)));
                        }
                    }
                }
                Ok(s)
            }

            /// Appends the section as TOML, every key with its value (defaults included),
            /// under the header `[section]`.
            pub fn write_toml(&self, section: &str, out: &mut String) {
                out.push_str(&format!("[{section}]\n"));
                $(out.push_str(&format!(
                    "{} = {}\n",
                    stringify!($key),
                    <$ty as $crate::params::ParamValue>::toml_text(&self.$key)
                ));)*
            }

            /// Every number parameter (`f32`/`f64` as reals; `u32`, `i32` and `bool` as
            /// integers; not `u64` or `String`), in declaration order.
            pub fn param_numbers(&self) -> Vec<(&'static str, $crate::params::ParamNumber)> {
                let mut out = Vec::new();
                $(if let Some(n) = <$ty as $crate::params::ParamValue>::to_number(&self.$key) {
                    out.push((stringify!($key), n));
                })*
                out
            }

            /// Sets `key` from a number, range- and type-checked exactly as [`read`](Self::read)
            /// checks the file (an integer parameter takes only an integral value, a boolean 0
            /// or 1); `Ok(false)` if the section has no such key. The error names no file.
            pub fn set_param_number(&mut self, key: &str, value: f64) -> Result<bool, $crate::error::ConfigError> {
                let ctx = $crate::params::Ctx { file: "", section: $section };
                match key {
                    $(stringify!($key) => {
                        let Some(v) = <$ty as $crate::params::ParamValue>::number_value(value) else {
                            return Err(ctx.error(key, "is not a number parameter"));
                        };
                        self.$key = <$ty as $crate::params::ParamValue>::parse(&v, &ctx, key, $min as f64, $max as f64)?;
                        Ok(true)
                    })*
                    _ => Ok(false),
                }
            }

            /// The value of `key` as TOML text; `None` if the section has no such key.
            pub fn param_text(&self, key: &str) -> Option<String> {
                match key {
                    $(stringify!($key) => Some(<$ty as $crate::params::ParamValue>::toml_text(&self.$key)),)*
                    _ => None,
                }
            }
        }

        impl $crate::params::Section for $name {
            fn name(&self) -> &'static str {
                $section
            }
            fn param_numbers(&self) -> Vec<(&'static str, $crate::params::ParamNumber)> {
                $name::param_numbers(self)
            }
            fn set_param_number(&mut self, key: &str, value: f64) -> Result<bool, $crate::error::ConfigError> {
                $name::set_param_number(self, key, value)
            }
            fn param_text(&self, key: &str) -> Option<String> {
                $name::param_text(self, key)
            }
            fn write_toml(&self, section: &str, out: &mut String) {
                $name::write_toml(self, section, out)
            }
        }
    };
}

/// "unknown key", with the closest known key suggested when one is close.
pub fn unknown_key_reason(key: &str, known: &[ParamInfo]) -> String {
    let best = known
        .iter()
        .map(|p| {
            (
                edit_distance(&key.to_ascii_uppercase(), &p.name.to_ascii_uppercase()),
                p.name,
            )
        })
        .min_by_key(|(d, _)| *d);
    match best {
        Some((d, name)) if d <= 3 => format!("is not a known key (did you mean {name}?)"),
        _ => "is not a known key".to_owned(),
    }
}

/// Levenshtein distance between `a` and `b`, for "did you mean" suggestions.
pub(crate) fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.iter().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            let cost = usize::from(ca != cb);
            cur[j + 1] = (prev[j] + cost).min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// What is done to every declared section alike: printing it, and its PX4 parameters by
/// name (what a ground station lists and sets). [`param_section!`] implements it.
pub trait Section {
    /// The TOML section (`"position"`, `"actuator.mavlink"`).
    fn name(&self) -> &'static str;
    /// Every number parameter, in declaration order.
    fn param_numbers(&self) -> Vec<(&'static str, ParamNumber)>;
    /// Sets `key` from a number, checked as the file is; `Ok(false)` if the section has no
    /// such key.
    fn set_param_number(&mut self, key: &str, value: f64) -> Result<bool, ConfigError>;
    /// The value of `key` as TOML text.
    fn param_text(&self, key: &str) -> Option<String>;
    /// Appends the section as TOML under `[section]`.
    fn write_toml(&self, section: &str, out: &mut String);
}

/// Declares the configuration: every [`param_section!`] section of the file, named once, in
/// file order, and what the file holds beside them (the mixer's rotors, the logger's
/// per-topic intervals, the roles' runtime settings). A new section is one line here.
#[macro_export]
macro_rules! config_sections {
    ($($field:ident: $ty:ident),* $(,)?) => {
        /// A validated configuration: every section of one file, defaults included.
        #[derive(Debug, Clone, PartialEq)]
        pub struct Config {
            /// Where it was read from.
            pub file: String,
            $(
                #[doc = concat!("The [`", stringify!($ty), "`].")]
                pub $field: $ty,
            )*
            /// `[mixer]`: MC_AIRMODE and the rotor geometry (CA_ROTOR*).
            pub mixer: $crate::mixer::MixerSection,
            /// `[logger.interval_ms]`: the least interval between two logged samples of a
            /// topic, by PX4 topic name [ms] (a topic not listed: every sample).
            pub log_intervals_ms: std::collections::BTreeMap<String, u32>,
            /// `[runtime.<role>]`, indexed by `Role as usize`.
            pub roles: [$crate::runtime::RoleSection; rtflight_laws::schedule::Role::COUNT],
            /// `[[faults.sensor]]`: the sensor faults the plant injects, in file order.
            pub sensor_faults: Vec<$crate::faults::SensorFaultSpec>,
        }

        /// The TOML names of the declared sections, in file order.
        pub const SECTION_NAMES: &[&str] = &[$($ty::SECTION),*];

        impl Config {
            /// Every declared section.
            pub fn sections(&self) -> Vec<&dyn $crate::params::Section> {
                vec![$(&self.$field),*]
            }

            /// Every declared section, to change.
            pub fn sections_mut(&mut self) -> Vec<&mut dyn $crate::params::Section> {
                vec![$(&mut self.$field),*]
            }

            /// Reads every declared section from `root` (absent keys keep their defaults),
            /// with the parts the file holds beside them.
            pub(crate) fn read_sections(
                root: &toml::Table,
                file: &str,
                mixer: $crate::mixer::MixerSection,
                log_intervals_ms: std::collections::BTreeMap<String, u32>,
                roles: [$crate::runtime::RoleSection; rtflight_laws::schedule::Role::COUNT],
                sensor_faults: Vec<$crate::faults::SensorFaultSpec>,
            ) -> Result<Self, $crate::error::ConfigError> {
                Ok(Self {
                    file: file.to_owned(),
                    $(
                        $field: $ty::read(
                            $crate::tables::own_table(root, $ty::SECTION, file)?.as_ref(),
                            file,
                        )?,
                    )*
                    mixer,
                    log_intervals_ms,
                    roles,
                    sensor_faults,
                })
            }
        }
    };
}
