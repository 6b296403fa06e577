//! What every stage's parameters share: the range checks their `validate`s use, the error
//! they return, and the run's work budgets (`[run]`), which stages 1, 5, 6 and 10 read.

use serde::{Deserialize, Serialize};

/// Work and memory budgets: a schedule or object that implies more is refused with an error
/// that names the budget, before anything is allocated.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RunLimits {
    /// Most surface cloud points one object may imply (surface area / `object.voxel_m`^2).
    pub max_cloud_points: u64,
    /// Most triangles one object mesh may have.
    pub max_triangles: u64,
    /// Most approach steps per candidate (`approach.max_travel_m / approach.step_m`).
    pub max_approach_steps: u64,
    /// Most objective evaluations per swarm phase (`particles * iterations`).
    pub max_pso_evaluations: u64,
    /// Most physics substeps per shake test (simulated time / `timestep_s` * `substeps`).
    pub max_shake_steps: u64,
}

impl Default for RunLimits {
    fn default() -> Self {
        Self {
            max_cloud_points: 2_000_000,
            max_triangles: 20_000_000,
            max_approach_steps: 10_000,
            max_pso_evaluations: 100_000,
            max_shake_steps: 200_000,
        }
    }
}

impl RunLimits {
    /// Checks each budget's range; the message names the key.
    pub fn validate(&self) -> ParamResult {
        in_range_int("run.max_cloud_points", self.max_cloud_points, 1, 100_000_000)?;
        in_range_int("run.max_triangles", self.max_triangles, 1, 200_000_000)?;
        in_range_int("run.max_approach_steps", self.max_approach_steps, 1, 10_000_000)?;
        in_range_int("run.max_pso_evaluations", self.max_pso_evaluations, 1, 100_000_000)?;
        in_range_int("run.max_shake_steps", self.max_shake_steps, 1, 100_000_000)
    }
}

/// A parameter outside its range; the message names the TOML key (`object.voxel_m`), the
/// range and the value.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct InvalidParam(pub String);

/// What a parameter struct's `validate` returns.
pub type ParamResult = Result<(), InvalidParam>;

/// Checks that `v` is finite and within `[lo, hi]`; the message names the key and the range.
pub fn in_range<T: Into<f64> + Copy + std::fmt::Display>(key: &str, v: T, lo: f64, hi: f64) -> ParamResult {
    let x: f64 = v.into();
    // Relative slack of 1e-6 so an f32 written as the bound itself (1e-5) is inside.
    let slack = |b: f64| b.abs() * 1e-6;
    if x.is_finite() && x >= lo - slack(lo) && x <= hi + slack(hi) {
        Ok(())
    } else {
        Err(InvalidParam(format!("`{key}` must be in [{lo}, {hi}], got {v}")))
    }
}

/// Checks that the integer `v` lies within `[lo, hi]`; the message names the key and the range.
pub fn in_range_int<T: TryInto<u64> + Copy + std::fmt::Display>(key: &str, v: T, lo: u64, hi: u64) -> ParamResult {
    match v.try_into() {
        Ok(x) if (lo..=hi).contains(&x) => Ok(()),
        _ => Err(InvalidParam(format!("`{key}` must be in [{lo}, {hi}], got {v}"))),
    }
}
