//! Run-time choices by name: one table per enum generates the enum, its `ALL`, its names
//! and aliases, `Display` and a `FromStr` whose error ([`UnknownName`]) lists the names.
//!
//! [`BvKind`](super::volume::BvKind), [`BuilderKind`](super::BuilderKind),
//! [`TraversalKind`](super::TraversalKind) and the renderer's `IntersectKind` and `Layout`
//! are written as such tables; adding a choice is one line of its table.

use std::fmt;

/// A name that no choice of a kind answers to: what was given, and every name there is.
///
/// ```
/// use bvhrender::bvh::TraversalKind;
/// let err = "bfs".parse::<TraversalKind>().unwrap_err();
/// assert_eq!(err.given(), "bfs");
/// assert_eq!(err.to_string(), "unknown traversal 'bfs' (one of: dfs, ordered, pqueue)");
/// ```
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UnknownName {
    what: &'static str,
    given: String,
    names: Vec<&'static str>,
}

impl UnknownName {
    /// `given` is not one of `names`, the names of a `what` ("traversal", "builder", …).
    pub fn new(
        what: &'static str,
        given: &str,
        names: impl IntoIterator<Item = &'static str>,
    ) -> Self {
        Self {
            what,
            given: given.to_owned(),
            names: names.into_iter().collect(),
        }
    }

    /// What kind of choice was asked for ("bounding volume", "builder", …).
    pub fn what(&self) -> &'static str {
        self.what
    }

    /// The name given.
    pub fn given(&self) -> &str {
        &self.given
    }

    /// Every name there is, in table order.
    pub fn names(&self) -> &[&'static str] {
        &self.names
    }
}

impl fmt::Display for UnknownName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "unknown {} '{}' (one of: {})",
            self.what,
            self.given,
            self.names.join(", ")
        )
    }
}

impl std::error::Error for UnknownName {}

/// The table macro of a named choice:
///
/// ```text
/// named_kinds! {
///     /// docs
///     #[derive(..)]
///     pub enum Name: "what it is" {
///         /// docs
///         Variant = "name" | "alias", ...;
///         ...
///     }
/// }
/// ```
///
/// generates the enum, `ALL` (in table order), `name()`, `from_name()` (a name or an alias,
/// exactly), `Display` and `FromStr` (by `from_name`, failing with [`UnknownName`]). The
/// names are any constant `&'static str` expressions.
macro_rules! named_kinds {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident : $what:literal {
            $(
                $(#[$vmeta:meta])*
                $variant:ident = $label:expr $(, aliases [$($alias:literal),*])?;
            )+
        }
    ) => {
        $(#[$meta])*
        $vis enum $name {
            $( $(#[$vmeta])* $variant, )+
        }

        impl $name {
            /// Every choice, in the order of its table.
            pub const ALL: [$name; [$(stringify!($variant)),+].len()] = [$($name::$variant),+];

            /// The name the command line uses.
            pub const fn name(self) -> &'static str {
                match self {
                    $( $name::$variant => $label, )+
                }
            }

            /// The choice called `name` (or one of its aliases) exactly.
            pub fn from_name(name: &str) -> Option<Self> {
                Self::ALL.into_iter().find(|k| {
                    k.name() == name || k.aliases().contains(&name)
                })
            }

            /// The other names this choice answers to.
            pub const fn aliases(self) -> &'static [&'static str] {
                match self {
                    $( $name::$variant => &[$($($alias),*)?], )+
                }
            }

            /// The error of a name that is none of these.
            fn unknown(given: &str) -> $crate::bvh::UnknownName {
                $crate::bvh::UnknownName::new($what, given, Self::ALL.map(Self::name))
            }
        }

        impl ::std::fmt::Display for $name {
            fn fmt(&self, f: &mut ::std::fmt::Formatter<'_>) -> ::std::fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}

/// [`named_kinds!`] plus the plain `FromStr`: a name or an alias, exactly.
macro_rules! named_choice {
    ($($table:tt)*) => {
        $crate::bvh::names::named_kinds! { $($table)* }
        $crate::bvh::names::plain_from_str!($($table)*);
    };
}

/// The `FromStr` of [`named_choice!`]: finds the enum's name in the table and implements it.
macro_rules! plain_from_str {
    ($(#[$meta:meta])* $vis:vis enum $name:ident $($rest:tt)*) => {
        impl ::std::str::FromStr for $name {
            type Err = $crate::bvh::UnknownName;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                Self::from_name(s).ok_or_else(|| Self::unknown(s))
            }
        }
    };
}

pub(crate) use {named_choice, named_kinds, plain_from_str};
