//! The laws, one file each, and [`AnyLaw`]: the one table that names them.

use nalgebra::Vector2;
use vservo_model::{ArmParams, Law, Scenario};

use crate::law::{ControlLaw, LawInput};

/// Declares the law modules and builds [`AnyLaw`], the one place that lists
/// them: `variant: module::Type`.
macro_rules! laws {
    ($($variant:ident: $module:ident::$ty:ident),* $(,)?) => {
        $(
            pub mod $module;
        )*

        /// One of the laws, chosen once at start; dispatch is a `match`, so a
        /// step calls the law directly.
        pub enum AnyLaw {
            $(
                #[doc = concat!("[`", stringify!($module), "::", stringify!($ty), "`]")]
                $variant($module::$ty),
            )*
        }

        impl AnyLaw {
            /// The law named `law`, set up for the scenario.
            pub fn new(law: Law, sc: &Scenario, model: &ArmParams) -> Self {
                match law {
                    $(Law::$variant => AnyLaw::$variant(<$module::$ty as ControlLaw>::new(sc, model)),)*
                }
            }

            /// Which law.
            pub fn law(&self) -> Law {
                match self {
                    $(AnyLaw::$variant(_) => <$module::$ty as ControlLaw>::LAW,)*
                }
            }

            /// See [`ControlLaw::uses_target_motion`].
            pub fn uses_target_motion(&self) -> bool {
                match self {
                    $(AnyLaw::$variant(l) => l.uses_target_motion(),)*
                }
            }

            /// See [`ControlLaw::reads_truth`].
            pub fn reads_truth(&self) -> bool {
                match self {
                    $(AnyLaw::$variant(l) => l.reads_truth(),)*
                }
            }

            /// See [`ControlLaw::torque`].
            pub fn torque<const F: usize>(&self, x: &LawInput<'_, F>) -> Option<Vector2<f64>> {
                match self {
                    $(AnyLaw::$variant(l) => l.torque(x),)*
                }
            }
        }
    };
}

laws! {
    Full: full::Full,
    Accel: accel::Accel,
    Simplified: simplified::Simplified,
    TaskCt: task_ct::TaskCt,
    KellyPd: kelly_pd::KellyPd,
    Ibvs: ibvs::Ibvs,
}
