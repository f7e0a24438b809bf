//! Which reading of the paper's reward terms the reward charges (issue 34).
//!
//! The paper's formula reached us through a text scrape, `(1-κ) ρ1 η^T η + κ (ρ2 v + ρ3 a^T a)`;
//! SPEC §1 reads it as the squared distance, the linear relative speed and the squared action.
//! Each term is the norm of a 2-vector (η, Δη/dt, a) or its square; the options give the other
//! power of each, so that every reading of the same three terms is one setting away.

use serde::{Deserialize, Serialize};

use super::config::EpisodeSums;

/// How one reward term charges the Euclidean norm |x| of its vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TermForm {
    /// The norm itself, |x| (not the per-axis absolute values |x_y| + |x_z|).
    Norm,
    /// The squared norm, |x|^2 = x^T x.
    Squared,
}

impl TermForm {
    /// The term of a vector whose norm is `norm` and whose squared norm is `squared` (both are
    /// passed so that the SPEC terms are computed exactly as they always were, with no round
    /// trip through a square root).
    fn of(self, norm: impl FnOnce() -> f64, squared: impl FnOnce() -> f64) -> f64 {
        match self {
            Self::Norm => norm(),
            Self::Squared => squared(),
        }
    }
}

/// The form of each reward term: `env.reward.position`, `env.reward.speed`,
/// `env.reward.action`. The default is SPEC §1's reading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardReading {
    /// The position term, of |η_{t+1}| (SPEC: squared).
    pub position: TermForm,
    /// The speed term, of |η_{t+1} - η_t| / dt (SPEC: the norm).
    pub speed: TermForm,
    /// The action term, of the clipped normalised action |a| (SPEC: squared).
    pub action: TermForm,
}

impl Default for RewardReading {
    fn default() -> Self {
        Self::SPEC
    }
}

impl RewardReading {
    /// SPEC §1's reading: `|η|^2`, `|Δη|/dt`, `|a|^2`.
    pub const SPEC: Self = Self {
        position: TermForm::Squared,
        speed: TermForm::Norm,
        action: TermForm::Squared,
    };

    /// All eight readings, the SPEC's first.
    pub fn all() -> Vec<Self> {
        use TermForm::{Norm, Squared};
        let flip = |f: TermForm| if f == Norm { Squared } else { Norm };
        let s = Self::SPEC;
        let mut out = Vec::with_capacity(8);
        for position in [s.position, flip(s.position)] {
            for speed in [s.speed, flip(s.speed)] {
                for action in [s.action, flip(s.action)] {
                    out.push(Self {
                        position,
                        speed,
                        action,
                    });
                }
            }
        }
        out
    }

    /// True for SPEC §1's reading.
    pub fn is_spec(&self) -> bool {
        *self == Self::SPEC
    }

    /// This reading's terms of a step whose SPEC terms are `spec` (|η|^2, |Δη|/dt, |a|^2).
    pub fn terms(&self, spec: &EpisodeSums) -> EpisodeSums {
        EpisodeSums {
            position: self.position.of(|| spec.position.sqrt(), || spec.position),
            speed: self.speed.of(|| spec.speed, || spec.speed * spec.speed),
            action: self.action.of(|| spec.action.sqrt(), || spec.action),
        }
    }

    /// A short label such as `|eta|^2, |d eta|/dt, |a|^2`.
    pub fn label(&self) -> String {
        let t = |f: TermForm, norm: &str, squared: &str| match f {
            TermForm::Norm => norm.to_string(),
            TermForm::Squared => squared.to_string(),
        };
        format!(
            "{}, {}, {}",
            t(self.position, "|eta|", "|eta|^2"),
            t(self.speed, "|d eta|/dt", "(|d eta|/dt)^2"),
            t(self.action, "|a|", "|a|^2")
        )
    }
}
