//! The laws, one file each, and [`AnyLaw`]: the one table that names them.

use vservo_model::{Law, Scenario};

use crate::law::{ArmStep, ControlLaw, Joints};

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
            pub fn new(law: Law, sc: &Scenario) -> Self {
                match law {
                    $(Law::$variant => AnyLaw::$variant(<$module::$ty as ControlLaw>::new(sc)),)*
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

            /// See [`ControlLaw::task_length_error`].
            pub fn task_length_error(&self) -> Option<f64> {
                match self {
                    $(AnyLaw::$variant(l) => l.task_length_error(),)*
                }
            }

            /// See [`ControlLaw::torque`].
            pub fn torque<A: ArmStep>(&self, x: &A) -> Option<Joints> {
                match self {
                    $(AnyLaw::$variant(l) => l.torque(x),)*
                }
            }
        }
    };
}

#[cfg(test)]
mod test_arm;

laws! {
    Full: full::Full,
    Accel: accel::Accel,
    Simplified: simplified::Simplified,
    TaskCt: task_ct::TaskCt,
    KellyPd: kelly_pd::KellyPd,
    Ibvs: ibvs::Ibvs,
    IbvsAdaptive: ibvs_adaptive::IbvsAdaptive,
}
