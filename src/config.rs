//! The run config: every tunable parameter of every stage, read from a schedule file
//! (`schedules/*.toml`), one section per stage.
//!
//! Each section's struct lives beside the stage that reads it and has its own `validate`;
//! this module composes them, parses the TOML and checks the work the whole run implies
//! against the `[run]` budgets. Defaults live in the sections' `Default` impls only;
//! `schedules/default.toml` spells them out with comments. Unknown keys and out-of-range values
//! are errors naming the key.

use crate::error::{Error, Result};
use crate::grasp::approach::ApproachParams;
use crate::grasp::c_shape::FitCShapeParams;
use crate::grasp::hand_object::{ContactParams, ShapeComplementarityParams};
use crate::grasp::local_frame::OrientParams;
use crate::grasp::pairing::PairHandsParams;
use crate::grasp::refine::CloseFingersParams;
use crate::grasp::sampling::SamplePointsParams;
use crate::hand::urdf::HandParams;
use crate::metrics::MetricsParams;
use crate::object::params::ObjectParams;
use crate::params::{InvalidParam, ParamResult, RunLimits};
use crate::physics::params::ShakeTestParams;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The whole run config, one section per stage.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    pub object: ObjectParams,
    pub hands: HandParams,
    pub sample_points: SamplePointsParams,
    pub orient: OrientParams,
    pub fit_c_shape: FitCShapeParams,
    pub approach: ApproachParams,
    pub close_fingers: CloseFingersParams,
    pub contacts: ContactParams,
    pub shape_complementarity: ShapeComplementarityParams,
    pub pair_hands: PairHandsParams,
    pub metrics: MetricsParams,
    pub shake_test: ShakeTestParams,
    pub run: RunLimits,
}

impl RunConfig {
    /// Parses a run config from schedule TOML text; `path` names the source in errors.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self> {
        let config: RunConfig = toml::from_str(text).map_err(|e| Error::Schedule {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        config.validate().map_err(|e| Error::Schedule {
            path: path.to_path_buf(),
            message: e.0,
        })?;
        Ok(config)
    }

    /// Reads and validates a schedule file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::error::read_text_bounded(path, "the schedule", crate::error::MAX_TEXT_BYTES)?;
        Self::from_toml(&text, path)
    }

    /// Checks every section's ranges (see the table in docs/objects.md) with its own `validate`,
    /// then the work budgets of `[run]`; the message names the offending key and its range.
    pub fn validate(&self) -> ParamResult {
        self.object.validate()?;
        self.hands.validate()?;
        self.sample_points.validate()?;
        self.orient.validate()?;
        self.fit_c_shape.validate()?;
        self.approach.validate()?;
        self.close_fingers.validate()?;
        self.contacts.validate()?;
        self.shape_complementarity.validate()?;
        self.pair_hands.validate()?;
        self.metrics.validate()?;
        self.shake_test.validate()?;
        self.run.validate()?;
        self.validate_budgets()
    }

    /// The work the config implies per entity, against the `[run]` budgets.
    fn validate_budgets(&self) -> ParamResult {
        let r = &self.run;
        let a = &self.approach;
        // Without a travel limit the approach stops past the object, and in any case after
        // `run.max_approach_steps` steps (grasp::approach).
        if let Some(travel) = a.max_travel_m {
            over_budget(
                "approach.max_travel_m / approach.step_m",
                (travel / a.step_m).ceil() as u64,
                "run.max_approach_steps",
                r.max_approach_steps,
            )?;
        }
        let pso = &self.close_fingers.pso;
        let evaluations = pso.particles as u64 * pso.iterations.max(1) as u64;
        over_budget(
            "close_fingers.pso.particles * iterations",
            evaluations,
            "run.max_pso_evaluations",
            r.max_pso_evaluations,
        )?;
        if self.shake_test.enabled {
            over_budget(
                "shake test simulated time / timestep_s * substeps",
                self.shake_test.physics.total_substeps(),
                "run.max_shake_steps",
                r.max_shake_steps,
            )?;
        }
        Ok(())
    }
}

/// An error when `work` exceeds the budget `limit` of the key `budget`.
fn over_budget(what: &str, work: u64, budget: &str, limit: u64) -> ParamResult {
    if work <= limit {
        Ok(())
    } else {
        Err(InvalidParam(format!(
            "{what} = {work} exceeds `{budget}` = {limit}; lower the stage's settings or raise `{budget}`"
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::refine::CloseMethod;
    use crate::object::params::SampleGeometry;

    #[test]
    fn empty_text_gives_defaults() {
        let s = RunConfig::from_toml("", Path::new("x.toml")).unwrap();
        assert_eq!(s, RunConfig::default());
    }

    #[test]
    fn unknown_key_is_named_in_the_error() {
        let err = RunConfig::from_toml("[approach]\nstep = 0.1\n", Path::new("bad.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("bad.toml") && err.contains("step"), "{err}");
    }

    #[test]
    fn unknown_section_is_an_error() {
        let err = RunConfig::from_toml("[aproach]\n", Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("aproach"), "{err}");
    }

    #[test]
    fn bad_value_is_named_in_the_error() {
        let err = RunConfig::from_toml("[object]\nvoxel_m = -1.0\n", Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("object.voxel_m"), "{err}");
    }

    #[test]
    fn weights_must_sum_to_one() {
        let err = RunConfig::from_toml("[metrics]\nalpha = 0.5\nbeta = 0.5\ngamma = 0.5\n", Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("metrics.alpha"), "{err}");
    }

    /// Issue 12: each of these values hung, aborted on allocation or was taken silently; each
    /// must now be an error naming its key.
    #[test]
    fn absurd_values_from_issue_12_are_errors_naming_the_key() {
        let cases = [
            ("[object]\nscale = 1e9\n", "object.scale"),
            ("[object]\nvoxel_m = 1e-9\n", "object.voxel_m"),
            ("[object]\nsamples_per_voxel = 1e9\n", "object.samples_per_voxel"),
            ("[object]\ndensity_kg_m3 = 1e30\n", "object.density_kg_m3"),
            ("[approach]\nstep_m = 1e-9\n", "approach.step_m"),
            (
                "[sample_points]\npoints_per_side = 4294967295\n",
                "sample_points.points_per_side",
            ),
            (
                "[close_fingers.pso]\nparticles = 4294967295\n",
                "close_fingers.pso.particles",
            ),
            (
                "[shake_test.physics]\nsubsteps = 100000000\n",
                "shake_test.physics.substeps",
            ),
            (
                "[shake_test.physics]\nsolver_iterations = 100000000\n",
                "shake_test.physics.solver_iterations",
            ),
            (
                "[shake_test.physics]\ntimestep_s = 1e-9\n",
                "shake_test.physics.timestep_s",
            ),
            ("[shake_test.physics]\nsettle_s = 1e9\n", "shake_test.physics.settle_s"),
            (
                "[shake_test.physics]\nsqueeze_s = 1e9\n",
                "shake_test.physics.squeeze_s",
            ),
            (
                "[shape_complementarity]\nradius_m = inf\n",
                "shape_complementarity.radius_m",
            ),
            ("[pair_hands]\nd_max_m = nan\n", "pair_hands.d_max_m"),
            ("[fit_c_shape]\nrotations_deg = [1e30]\n", "fit_c_shape.rotations_deg"),
        ];
        for (text, key) in cases {
            let err = RunConfig::from_toml(text, Path::new("s.toml"))
                .err()
                .unwrap_or_else(|| panic!("{key}: `{text}` was accepted"))
                .to_string();
            assert!(err.contains(key) && err.contains('['), "{key}: {err}");
        }
    }

    /// Issue 12: `approach.step_m` small but in range still implied a million steps.
    #[test]
    fn work_beyond_a_run_budget_is_an_error_naming_the_budget() {
        let cases = [
            (
                "[approach]\nstep_m = 1e-5\nmax_travel_m = 1.0\n",
                "run.max_approach_steps",
            ),
            (
                "[close_fingers.pso]\nparticles = 10000\niterations = 10000\n",
                "run.max_pso_evaluations",
            ),
            (
                "[shake_test.physics]\ntimestep_s = 1e-4\nsubsteps = 64\nsettle_s = 10.0\n",
                "run.max_shake_steps",
            ),
        ];
        for (text, budget) in cases {
            let err = RunConfig::from_toml(text, Path::new("s.toml")).unwrap_err().to_string();
            assert!(err.contains(budget), "{budget}: {err}");
        }
        let raised = "[approach]\nstep_m = 1e-5\nmax_travel_m = 1.0\n[run]\nmax_approach_steps = 100001\n";
        assert!(RunConfig::from_toml(raised, Path::new("s.toml")).is_ok());
    }

    #[test]
    fn units_and_sample_geometry_parse() {
        let s = RunConfig::from_toml(
            "[object]\nunits = \"mm\"\nsample_geometry = \"collision\"\n",
            Path::new("s"),
        )
        .unwrap();
        assert_eq!(s.object.units.metres(), 0.001);
        assert_eq!(s.object.sample_geometry, SampleGeometry::Collision);
    }

    #[test]
    fn method_parses_snake_case() {
        let s = RunConfig::from_toml("[close_fingers]\nmethod = \"close_until_contact\"\n", Path::new("s")).unwrap();
        assert_eq!(s.close_fingers.method, CloseMethod::CloseUntilContact);
    }
}

#[cfg(test)]
mod file_tests {
    use super::*;
    use crate::grasp::c_shape::{CShapeModel, FitCandidates};
    use crate::grasp::hand_object::{ContactMethod, PositionTerm};
    use crate::grasp::refine::CloseMethod;

    fn schedules_dir() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("schedules")
    }

    /// Collects every key path of a TOML table (array-of-table entries by index).
    fn keys(v: &toml::Value, prefix: &str, out: &mut Vec<String>) {
        match v {
            toml::Value::Table(t) => {
                for (k, x) in t {
                    let p = format!("{prefix}.{k}");
                    out.push(p.clone());
                    keys(x, &p, out);
                }
            }
            toml::Value::Array(a) if a.iter().all(|x| x.is_table()) => {
                for (i, x) in a.iter().enumerate() {
                    keys(x, &format!("{prefix}[{i}]"), out);
                }
            }
            _ => {}
        }
    }

    #[test]
    fn default_toml_spells_out_exactly_the_defaults() {
        let path = schedules_dir().join("default.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(RunConfig::from_toml(&text, &path).unwrap(), RunConfig::default());
        let mut in_file = Vec::new();
        keys(&toml::from_str::<toml::Value>(&text).unwrap(), "", &mut in_file);
        let mut in_code = Vec::new();
        keys(&toml::Value::try_from(RunConfig::default()).unwrap(), "", &mut in_code);
        in_file.push(".object.target_extent_m".into()); // unset by default: a comment in the file
        let missing: Vec<_> = in_code.iter().filter(|k| !in_file.contains(k)).collect();
        assert!(missing.is_empty(), "default.toml lacks {missing:?}");
    }

    #[test]
    fn every_bundled_schedule_parses() {
        for entry in std::fs::read_dir(schedules_dir()).unwrap() {
            let path = entry.unwrap().path();
            RunConfig::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        }
    }

    #[test]
    fn paper_schedule_states_the_papers_settings() {
        let s = RunConfig::load(&schedules_dir().join("paper.toml")).unwrap();
        assert_eq!(s.fit_c_shape.rotations_deg, vec![0.0, 45.0, 90.0, 135.0]);
        assert_eq!(s.fit_c_shape.candidates, FitCandidates::First);
        assert_eq!(s.fit_c_shape.model, CShapeModel::Published);
        assert_eq!(s.approach.min_enclosed, 1000);
        assert_eq!(s.object.voxel_m, 0.005);
        assert_eq!(s.object.target_extent_m, None, "the paper used the objects at scale 1");
        assert_eq!(s.pair_hands.max_pairs_per_object, 0, "240 was a count, not a cap");
        assert_eq!(s.close_fingers.method, CloseMethod::Pso);
        assert_eq!(
            s.metrics.dexterity_normaliser,
            crate::metrics::DexterityNormaliser::MaxSigmaMax,
            "eq. 12: the largest singular value over all objects"
        );
    }

    #[test]
    fn published_code_schedule_uses_the_codes_conventions() {
        let s = RunConfig::load(&schedules_dir().join("published_code.toml")).unwrap();
        assert_eq!(s.fit_c_shape.candidates, FitCandidates::EveryRotation);
        assert_eq!(s.approach.min_enclosed, 200);
        assert_eq!((s.approach.step_m, s.approach.max_travel_m), (0.005, None));
        assert_eq!(s.close_fingers.method, CloseMethod::CloseUntilContact);
        assert_eq!(s.contacts.method, ContactMethod::MatchedSurfacePoints);
        assert_eq!(s.shape_complementarity.position_term, PositionTerm::Distance);
        use crate::grasp::pairing::PairDistanceBetween;
        use crate::metrics::MomentOrigin;
        use crate::object::params::{LongAxisAlignment, ObjectOrigin};
        assert_eq!(s.object.align_long_axis, LongAxisAlignment::QuarterTurn);
        assert_eq!(s.object.origin, ObjectOrigin::FileOrigin);
        assert_eq!(s.metrics.moment_origin, MomentOrigin::FrameOrigin);
        assert!(!s.pair_hands.collision_test, "the code tests the distance only");
        assert_eq!(s.pair_hands.distance_between, PairDistanceBetween::PalmColliderCentres);
    }
}
