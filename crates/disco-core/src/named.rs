//! Choices by name: the enums a command line or a saved file names (`adam`,
//! `rllib`, `v3`), each with its one list of names, parsed and printed
//! through it ([`std::str::FromStr`], [`std::fmt::Display`]), an unknown
//! name a clear error listing the known ones.

/// Gives a fieldless enum its names: `ALL`, `name`, `from_name`, `FromStr`
/// and `Display`, from one list of `Variant => "name"`.
macro_rules! named {
    ($ty:ident, $what:literal, [$( $variant:ident => $name:literal ),+ $(,)?]) => {
        impl $ty {
            /// Every choice, in the order of its names.
            pub const ALL: &'static [$ty] = &[$( $ty::$variant ),+];

            /// The name, as the flag and the saved files take it.
            pub fn name(self) -> &'static str {
                match self {
                    $( $ty::$variant => $name, )+
                }
            }

            /// Parses a name; an unknown one is an error listing the known names.
            pub fn from_name(name: &str) -> $crate::error::Result<Self> {
                Self::ALL.iter().copied().find(|c| c.name() == name).ok_or_else(|| {
                    let known: Vec<&str> = Self::ALL.iter().map(|c| c.name()).collect();
                    $crate::error::DiscoError::invalid($what, name, format!("expected one of {}", known.join(", ")))
                })
            }
        }

        impl std::str::FromStr for $ty {
            type Err = $crate::error::DiscoError;
            fn from_str(s: &str) -> $crate::error::Result<Self> {
                Self::from_name(s)
            }
        }

        impl std::fmt::Display for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}

pub(crate) use named;

#[cfg(test)]
mod tests {
    use crate::environments::Integration;
    use crate::learning::dqn::{LossKind, Regime};
    use crate::networks::{ClipMode, OptimizerKind};

    /// Every name parses back to its choice, prints as itself, and is what
    /// serde writes (the saved configs and the flags cannot disagree).
    fn round_trips<T>(all: &[T])
    where
        T: Copy + PartialEq + std::fmt::Debug + std::fmt::Display + std::str::FromStr + serde::Serialize,
        <T as std::str::FromStr>::Err: std::fmt::Debug,
    {
        for &c in all {
            let name = c.to_string();
            assert_eq!(name.parse::<T>().unwrap(), c);
            assert_eq!(serde_json::to_string(&c).unwrap(), format!("\"{name}\""));
        }
    }

    #[test]
    fn names_round_trip_and_match_serde() {
        round_trips(Regime::ALL);
        round_trips(LossKind::ALL);
        round_trips(ClipMode::ALL);
        round_trips(OptimizerKind::ALL);
        round_trips(Integration::ALL);
        round_trips(crate::learning::saved::TaskKind::ALL);
    }

    #[test]
    fn an_unknown_name_lists_the_known_ones() {
        let e = "sgdm".parse::<OptimizerKind>().unwrap_err().to_string();
        assert!(
            e.contains("`optimizer`") && e.contains("sgdm") && e.contains("adam, rmsprop, sgd"),
            "{e}"
        );
    }
}
