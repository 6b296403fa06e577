//! Normalisation over a dataset and the combined score (DA2 eq. 6).

use super::BimanualMetrics;

/// Errors from building metric configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MetricsError {
    /// The score weights are not finite, non-negative and summing to 1.
    #[error("invalid score weights alpha={alpha}, beta={beta}, gamma={gamma}: {reason}")]
    InvalidWeights {
        alpha: f64,
        beta: f64,
        gamma: f64,
        reason: &'static str,
    },
}

/// Weights of the combined score `alpha*Q_for + beta*Q_dex + gamma*Q_tor`; each finite and
/// non-negative, summing to 1 (within 1e-6) so the score stays in `[0, 1]`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Weights {
    pub alpha: f64,
    pub beta: f64,
    pub gamma: f64,
}

impl Weights {
    /// Validated weights; fails when any is negative or non-finite, or when the sum differs
    /// from 1 by more than 1e-6.
    pub fn new(alpha: f64, beta: f64, gamma: f64) -> Result<Weights, MetricsError> {
        let err = |reason| MetricsError::InvalidWeights {
            alpha,
            beta,
            gamma,
            reason,
        };
        if ![alpha, beta, gamma].iter().all(|w| w.is_finite()) {
            return Err(err("every weight must be finite"));
        }
        if [alpha, beta, gamma].iter().any(|&w| w < 0.0) {
            return Err(err("every weight must be non-negative"));
        }
        if (alpha + beta + gamma - 1.0).abs() > 1e-6 {
            return Err(err("weights must sum to 1"));
        }
        Ok(Weights { alpha, beta, gamma })
    }
}

/// `Q_for = 1 - fc / max_fc`: 1 for a balanced grasp, 0 for the dataset's worst. When
/// `max_fc` is 0 every grasp in the dataset is balanced, so the result is 1.
pub fn normalised_force_closure(fc: f64, max_fc: f64) -> f64 {
    if max_fc == 0.0 {
        1.0
    } else {
        1.0 - fc / max_fc
    }
}

/// `Q_dex = sigma_min / max_sigma`: `max_sigma` is the dataset's largest singular value that
/// [`DexterityNormaliser`] names, so `Q_dex` is at most 1. When `max_sigma` is 0 no grasp has
/// any dexterity, so the result is 0.
pub fn normalised_dexterity(sigma_min: f64, max_sigma: f64) -> f64 {
    if max_sigma == 0.0 {
        0.0
    } else {
        sigma_min / max_sigma
    }
}

/// What `sigma_min(G)` is divided by to give `Q_dex` (`metrics.dexterity_normaliser`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DexterityNormaliser {
    /// The largest singular value over the whole dataset, the largest `sigma_max(G)` of any
    /// pair (the paper's eq. 12: "the largest singular value over all objects"). The most
    /// dexterous grasp scores below 1, by how far its own `G` is from isotropic.
    #[default]
    MaxSigmaMax,
    /// The largest `sigma_min(G)` over the dataset, so the most dexterous grasp scores 1
    /// (bimanus before issue 28, and every dataset normalised before the option existed).
    MaxSigmaMin,
}

impl DexterityNormaliser {
    /// The schedule's spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            DexterityNormaliser::MaxSigmaMax => "max_sigma_max",
            DexterityNormaliser::MaxSigmaMin => "max_sigma_min",
        }
    }

    /// The normaliser of records and settings written before `metrics.dexterity_normaliser`
    /// existed: they divided by the largest `sigma_min`.
    pub fn before_the_option() -> Self {
        DexterityNormaliser::MaxSigmaMin
    }
}

/// `sigma_max(G)` from the stored `inv_sigma_max = 1 / sigma_max(G)`; 0 when there is none
/// (no contact, or a value that is not a positive finite number).
pub fn sigma_max_from_inverse(inv_sigma_max: f64) -> f64 {
    if inv_sigma_max.is_finite() && inv_sigma_max > 0.0 {
        1.0 / inv_sigma_max
    } else {
        0.0
    }
}

/// The combined score `alpha*q_for + beta*q_dex + gamma*q_tor` (DA2 eq. 6).
pub fn combined_score(q_for: f64, q_dex: f64, q_tor: f64, weights: &Weights) -> f64 {
    weights.alpha * q_for + weights.beta * q_dex + weights.gamma * q_tor
}

/// The normalised metrics and combined score of one grasp.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NormalisedMetrics {
    pub q_force_closure: f64,
    pub q_dexterity: f64,
    pub q_torque: f64,
    pub score: f64,
}

/// Dataset-wide maxima of the force closure residual, of `sigma_min` and of `sigma_max`, needed
/// because both scores are normalised over the whole dataset, and which of the two singular
/// values divides `sigma_min` ([`DexterityNormaliser`]).
#[derive(Clone, Copy, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct DatasetNormaliser {
    pub max_fc: f64,
    pub max_sigma_min: f64,
    pub max_sigma_max: f64,
    pub dexterity: DexterityNormaliser,
}

impl DatasetNormaliser {
    /// An empty normaliser (maxima 0) that divides dexterity as `dexterity` says.
    pub fn with(dexterity: DexterityNormaliser) -> Self {
        Self {
            dexterity,
            ..Self::default()
        }
    }

    /// Collects the maxima from the raw metrics of a dataset (NaN and infinite values are
    /// ignored; an empty dataset gives maxima 0).
    pub fn new<'a>(metrics: impl IntoIterator<Item = &'a BimanualMetrics>, dexterity: DexterityNormaliser) -> Self {
        let mut n = Self::with(dexterity);
        for m in metrics {
            n.include(m.fc_residual, m.sigma_min, m.inv_sigma_max);
        }
        n
    }

    /// Takes one grasp's raw `fc_residual`, `sigma_min` and `inv_sigma_max` (as stored, the
    /// reciprocal of `sigma_max`) into the maxima, each only when finite, for callers that read
    /// the metrics column by column.
    pub fn include(&mut self, fc_residual: f64, sigma_min: f64, inv_sigma_max: f64) {
        if fc_residual.is_finite() {
            self.max_fc = self.max_fc.max(fc_residual);
        }
        if sigma_min.is_finite() {
            self.max_sigma_min = self.max_sigma_min.max(sigma_min);
        }
        self.max_sigma_max = self.max_sigma_max.max(sigma_max_from_inverse(inv_sigma_max));
    }

    /// The dataset maximum that divides `sigma_min`, as `self.dexterity` names it.
    pub fn dexterity_denominator(&self) -> f64 {
        match self.dexterity {
            DexterityNormaliser::MaxSigmaMax => self.max_sigma_max,
            DexterityNormaliser::MaxSigmaMin => self.max_sigma_min,
        }
    }

    /// Normalises one grasp's raw metrics; `q_torque` is the sign-fixed `torque_t`, which
    /// already lies in `[0, 1]`.
    pub fn normalise(&self, m: &BimanualMetrics, weights: &Weights) -> NormalisedMetrics {
        self.normalise_values(m.fc_residual, m.sigma_min, m.torque_t, weights)
    }

    /// [`DatasetNormaliser::normalise`] from the three raw values it uses.
    pub fn normalise_values(
        &self,
        fc_residual: f64,
        sigma_min: f64,
        torque_t: f64,
        weights: &Weights,
    ) -> NormalisedMetrics {
        let q_force_closure = normalised_force_closure(fc_residual, self.max_fc);
        let q_dexterity = normalised_dexterity(sigma_min, self.dexterity_denominator());
        let q_torque = torque_t;
        NormalisedMetrics {
            q_force_closure,
            q_dexterity,
            q_torque,
            score: combined_score(q_force_closure, q_dexterity, q_torque, weights),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(fc: f64, sigma: f64, t: f64) -> BimanualMetrics {
        raw_with_max(fc, sigma, 0.0, t)
    }

    /// Raw metrics with `sigma_max` too (stored as its reciprocal; 0 for none).
    fn raw_with_max(fc: f64, sigma: f64, sigma_max: f64, t: f64) -> BimanualMetrics {
        BimanualMetrics {
            fc_residual: fc,
            fc_residual_sq: fc * fc,
            ggt_min_eigenvalue: sigma * sigma,
            force_closure_ok: false,
            sigma_min: sigma,
            inv_sigma_max: if sigma_max > 0.0 { 1.0 / sigma_max } else { 0.0 },
            torque_eigenvector: [0.0; 6],
            torque_t: t,
            torque_t_sign_free: 0.0,
            torque_minor_eigenvector: [0.0; 6],
            torque_minor_t: 0.5,
            torque_minor_t_sign_free: 0.0,
        }
    }

    #[test]
    fn weights_reject_bad_sum_and_accept_good() {
        let err = Weights::new(0.5, 0.5, 0.5).expect_err("(0.5,0.5,0.5) sums to 1.5");
        let msg = err.to_string();
        assert!(msg.contains("0.5") && msg.contains("sum"), "message: {msg}");
        let w = Weights::new(0.4, 0.3, 0.3).expect("(0.4,0.3,0.3) sums to 1");
        assert_eq!((w.alpha, w.beta, w.gamma), (0.4, 0.3, 0.3), "accepted values");
    }

    #[test]
    fn weights_reject_negative_and_non_finite() {
        assert!(Weights::new(1.2, -0.2, 0.0).is_err(), "negative beta");
        assert!(Weights::new(f64::NAN, 0.5, 0.5).is_err(), "NaN alpha");
        assert!(Weights::new(f64::INFINITY, 0.0, 0.0).is_err(), "infinite alpha");
        assert!(Weights::new(1.0, 0.0, 0.0).is_ok(), "(1,0,0) is valid");
    }

    #[test]
    fn normalisations_match_formulas_and_zero_max_cases() {
        assert_eq!(normalised_force_closure(1.0, 4.0), 0.75, "fc 1 of 4");
        assert_eq!(normalised_force_closure(0.0, 0.0), 1.0, "fc max 0");
        assert_eq!(normalised_dexterity(0.5, 2.0), 0.25, "sigma 0.5 of 2");
        assert_eq!(normalised_dexterity(0.0, 0.0), 0.0, "sigma max 0");
    }

    #[test]
    fn combined_score_is_weighted_sum() {
        let w = Weights::new(0.4, 0.3, 0.3).unwrap();
        // 0.4*1 + 0.3*0.5 + 0.3*0 = 0.55
        assert!((combined_score(1.0, 0.5, 0.0, &w) - 0.55).abs() < 1e-12, "0.55 case");
    }

    #[test]
    fn dataset_normaliser_uses_dataset_maxima() {
        let data = [raw(2.0, 0.5, 0.5), raw(4.0, 1.0, 1.0), raw(0.0, 0.25, 0.0)];
        let norm = DatasetNormaliser::new(&data, DexterityNormaliser::MaxSigmaMin);
        assert_eq!(norm.max_fc, 4.0, "max fc");
        assert_eq!(norm.max_sigma_min, 1.0, "max sigma");
        let w = Weights::new(0.4, 0.3, 0.3).unwrap();
        let n = norm.normalise(&data[0], &w);
        // q_for = 1 - 2/4 = 0.5, q_dex = 0.5/1 = 0.5, q_tor = 0.5, score = 0.5.
        assert_eq!(n.q_force_closure, 0.5, "first grasp: q_for");
        assert_eq!(n.q_dexterity, 0.5, "first grasp: q_dex");
        assert_eq!(n.q_torque, 0.5, "first grasp: q_tor");
        assert!((n.score - 0.5).abs() < 1e-12, "first grasp: score {}", n.score);
        let empty = DatasetNormaliser::new(std::iter::empty(), DexterityNormaliser::MaxSigmaMax);
        assert_eq!((empty.max_fc, empty.max_sigma_max), (0.0, 0.0), "empty dataset");
        assert_eq!(empty.normalise(&data[0], &w).q_dexterity, 0.0, "empty dataset: q_dex");
    }

    /// Two pairs: sigma_min 0.5 and 1, sigma_max 2 and 4. Divided by the largest sigma_max (4)
    /// they score 0.125 and 0.25; by the largest sigma_min (1), 0.5 and 1.
    #[test]
    fn dexterity_normalisers_divide_by_their_maximum() {
        let data = [raw_with_max(0.0, 0.5, 2.0, 0.5), raw_with_max(0.0, 1.0, 4.0, 0.5)];
        let w = Weights::new(0.0, 1.0, 0.0).unwrap();
        let by_max = DatasetNormaliser::new(&data, DexterityNormaliser::MaxSigmaMax);
        assert_eq!(by_max.max_sigma_max, 4.0, "largest sigma_max");
        assert_eq!(by_max.dexterity_denominator(), 4.0, "max_sigma_max divides by it");
        let q: Vec<f64> = data.iter().map(|m| by_max.normalise(m, &w).q_dexterity).collect();
        assert_eq!(q, [0.125, 0.25], "max_sigma_max: q_dex");
        let by_min = DatasetNormaliser::new(&data, DexterityNormaliser::MaxSigmaMin);
        assert_eq!(
            by_min.dexterity_denominator(),
            1.0,
            "max_sigma_min divides by the largest sigma_min"
        );
        let q: Vec<f64> = data.iter().map(|m| by_min.normalise(m, &w).q_dexterity).collect();
        assert_eq!(q, [0.5, 1.0], "max_sigma_min: q_dex");
        assert_eq!(by_min.normalise(&data[1], &w).score, 1.0, "beta = 1: score is q_dex");
    }

    #[test]
    fn sigma_max_from_inverse_skips_missing_values() {
        assert_eq!(sigma_max_from_inverse(0.25), 4.0, "1 / 0.25");
        assert_eq!(sigma_max_from_inverse(0.0), 0.0, "no contact");
        assert_eq!(sigma_max_from_inverse(f64::NAN), 0.0, "NaN");
        assert_eq!(sigma_max_from_inverse(-1.0), 0.0, "negative");
    }

    #[test]
    fn dexterity_normaliser_reads_from_toml_and_rejects_other_names() {
        #[derive(serde::Deserialize)]
        struct M {
            n: DexterityNormaliser,
        }
        let read = |t: &str| toml::from_str::<M>(t).map(|m| m.n);
        assert_eq!(read("n = \"max_sigma_max\"").unwrap(), DexterityNormaliser::MaxSigmaMax);
        assert_eq!(read("n = \"max_sigma_min\"").unwrap(), DexterityNormaliser::MaxSigmaMin);
        assert!(read("n = \"sigma\"").is_err(), "unknown name");
    }
}
