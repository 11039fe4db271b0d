//! The registry: every metric's name type ([`Metric`], as the roadmap file and the CLI
//! spell it) and its implementation, one line each.
//!
//! A line `Variant = "name" => module::Implementation;` (with its doc comment, and
//! optionally `#[cfg(...)]`) makes the variant `Metric::Variant`, whose
//! [`name`](Metric::name) and [`FromStr`](std::str::FromStr) spelling is `name` and whose
//! [`implementation`](Metric::implementation) is the unit struct `Implementation`. The
//! file format stores the variant's identifier (serde), so a variant is never renamed.

use serde::{Deserialize, Serialize};

use super::{FeatureError, RoadmapMetric};

/// Generates [`Metric`], its names, parsing and implementations from the registry lines.
macro_rules! metric_registry {
    ($( $(#[doc = $doc:literal])* $(#[cfg($cfg:meta)])? $variant:ident = $name:literal => $implementation:path; )*) => {
        /// The metrics of the paper's Table I, by name (see the [registry](self)).
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
        pub enum Metric {
            $( $(#[doc = $doc])* $(#[cfg($cfg)])? $variant, )*
        }

        impl Metric {
            /// Every metric, in the registry's (Table I's) order.
            pub const ALL: [Self; {
                let mut count = 0;
                $( $(#[cfg($cfg)])? { count += 1; } )*
                count
            }] = [ $( $(#[cfg($cfg)])? Self::$variant, )* ];

            /// The short name: `img-l2`, `rp-l2`, `joint`, `itp-l2`, `st-hausdorff`.
            #[must_use]
            pub const fn name(self) -> &'static str {
                match self {
                    $( $(#[cfg($cfg)])? Self::$variant => $name, )*
                }
            }

            /// The metric's implementation.
            #[must_use]
            pub fn implementation(self) -> &'static dyn RoadmapMetric {
                match self {
                    $( $(#[cfg($cfg)])? Self::$variant => &$implementation, )*
                }
            }
        }
    };
}

metric_registry! {
    /// L2 on the flattened foreground images.
    ImgL2 = "img-l2" => super::img_l2::ImgL2;
    /// L2 on random projections of the foreground images.
    RpL2 = "rp-l2" => super::rp_l2::RpL2;
    /// Sum of circular joint-angle distances.
    Joint = "joint" => super::joint::JointAngles;
    /// L2 on the concatenated ideal tracked points.
    ItpL2 = "itp-l2" => super::itp_l2::ItpL2;
    /// Sum over links of the Hausdorff distances of Shi-Tomasi features.
    StHausdorff = "st-hausdorff" => super::st_hausdorff::StHausdorff;
    /// Test only: L1 on the random projections (the template of a new metric).
    #[cfg(test)]
    RpL1 = "rp-l1" => super::rp_l1::RpL1;
}

impl Metric {
    /// True for metrics that are L2 on a [`FeatureMatrix`](super::FeatureMatrix) (exact
    /// GEMM k-NN): [`FeatureForm::Vectors`](super::FeatureForm::Vectors) under L2, and
    /// the stored foregrounds.
    #[must_use]
    pub fn is_l2(self) -> bool {
        use super::{FeatureForm, VectorDistance};
        matches!(self.implementation().form(), FeatureForm::Foregrounds | FeatureForm::Vectors(VectorDistance::L2))
    }
}

impl std::fmt::Display for Metric {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Metric {
    type Err = FeatureError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL.into_iter().find(|m| m.name() == s).ok_or_else(|| {
            let names: Vec<&str> = Self::ALL.iter().map(|m| m.name()).collect();
            FeatureError::Parameter(format!("unknown metric {s:?} ({})", names.join(", ")))
        })
    }
}
