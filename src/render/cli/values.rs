//! The values of the flags that name a library choice: parsed by the library's own
//! `FromStr`, listed in `--help`, or `auto`.

use std::ffi::OsStr;
use std::fmt;
use std::marker::PhantomData;
use std::str::FromStr;

use clap::builder::{PossibleValue, TypedValueParser};

use super::super::{BuilderChoice, IntersectKind, Layout};
use crate::bvh::volume::BvKind;
use crate::bvh::TraversalKind;

/// A flag value parsed by the library's own `FromStr` (so every spelling it accepts — `kdop6`,
/// `sphere,aabb` — works and its message, which lists the names, is the error), with `names`
/// listed as the possible values in `--help`.
#[derive(Clone)]
pub(super) struct LibraryNames<T> {
    names: Vec<&'static str>,
    parsed: PhantomData<fn() -> T>,
}

impl<T> LibraryNames<T> {
    fn new(names: impl IntoIterator<Item = &'static str>) -> Self {
        Self {
            names: names.into_iter().collect(),
            parsed: PhantomData,
        }
    }
}

impl<T> TypedValueParser for LibraryNames<T>
where
    T: FromStr + Clone + Send + Sync + 'static,
    T::Err: fmt::Display,
{
    type Value = T;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &OsStr,
    ) -> Result<T, clap::Error> {
        let flag = arg.map(ToString::to_string).unwrap_or_default();
        let invalid = |message: String| {
            clap::Error::raw(
                clap::error::ErrorKind::InvalidValue,
                format!(
                    "invalid value '{}' for '{flag}': {message}\n",
                    value.to_string_lossy()
                ),
            )
            .with_cmd(cmd)
        };
        let text = value.to_str().ok_or_else(|| invalid("not UTF-8".into()))?;
        text.parse::<T>().map_err(|e| invalid(e.to_string()))
    }

    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        Some(Box::new(self.names.iter().map(|&n| PossibleValue::new(n))))
    }
}

/// A flag value that is either `auto` (chosen by [`auto::choose`](crate::render::auto::choose)) or
/// one the library names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OrAuto<T> {
    /// Let the cost model pick.
    Auto,
    /// This one.
    Given(T),
}

impl<T: FromStr> FromStr for OrAuto<T>
where
    T::Err: fmt::Display,
{
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s == AUTO {
            return Ok(OrAuto::Auto);
        }
        s.parse::<T>()
            .map(OrAuto::Given)
            .map_err(|e| format!("{e}, or {AUTO}"))
    }
}

impl<T> OrAuto<T> {
    pub(super) fn given_or(self, default: T) -> T {
        match self {
            OrAuto::Auto => default,
            OrAuto::Given(t) => t,
        }
    }
}

/// The value of `--bv` and `--builder` that leaves the choice to the cost model.
pub(super) const AUTO: &str = "auto";

/// `--builder` values: the library's builders, `brute`, then `auto`.
pub(super) fn builder_parser() -> LibraryNames<OrAuto<BuilderChoice>> {
    LibraryNames::new(BuilderChoice::all().map(BuilderChoice::name).chain([AUTO]))
}

/// `--traverse` values, from [`TraversalKind::ALL`].
pub(super) fn traversal_parser() -> LibraryNames<TraversalKind> {
    LibraryNames::new(TraversalKind::ALL.map(TraversalKind::name))
}

/// `--bv` values, from [`BvKind::ALL`] (the parse also takes `kdop6` for `aabb` and an
/// intersection's parts in either order), then `auto`.
pub(super) fn bv_parser() -> LibraryNames<OrAuto<BvKind>> {
    LibraryNames::new(BvKind::ALL.map(BvKind::name).into_iter().chain([AUTO]))
}

/// `--intersect` values.
pub(super) fn intersect_parser() -> LibraryNames<IntersectKind> {
    LibraryNames::new(IntersectKind::ALL.map(IntersectKind::name))
}

/// `--layout` values.
pub(super) fn layout_parser() -> LibraryNames<Layout> {
    LibraryNames::new(Layout::ALL.map(Layout::name))
}
