//! Neural networks for the planner: the tanh [`Mlp`], the [`Lstm`], their weights file
//! ([`io`]), the [`ModelCard`], and [`Policy`], the inference façade the flight stack and the
//! evaluators use. Training (in the `policy` crate) builds on the same types, so the parameter
//! layout it saves is by construction the one `Policy` loads. The math does no I/O; only
//! [`io`] and [`Policy::load`] touch files.
//!
//! A model directory holds `card.json` and `model.safetensors` with tensors
//! `actor.{l}.weight|bias` (the Gaussian-mean MLP), `critic.{l}.…`, `log_std`, and for
//! `arch = lstm` also `actor_lstm.*` / `critic_lstm.*` (PyTorch `nn.LSTM` names).

// Index loops mirror the math (gates, layers, tensors) better than iterator chains here.
#![allow(clippy::needless_range_loop)]

pub mod bf16;
pub mod card;
pub mod dynamics;
pub mod gemm;
pub mod io;
pub mod lstm;
pub mod mlp;
pub mod ops;
#[cfg(target_arch = "x86_64")]
mod ops_avx512;

pub use card::{ActionScaling, Arch, ModelCard, RewardWeights};
pub use io::Tensors;
pub use lstm::{Lstm, LstmSeqWork, LstmStepWork};
pub use mlp::{Mlp, MlpWork};

use std::path::Path;

pub const CARD_FILE: &str = "card.json";
pub const WEIGHTS_FILE: &str = "model.safetensors";
pub const ACTOR: &str = "actor";
pub const CRITIC: &str = "critic";
pub const ACTOR_LSTM: &str = "actor_lstm";
pub const CRITIC_LSTM: &str = "critic_lstm";
pub const LOG_STD: &str = "log_std";

#[derive(Debug)]
pub enum NetError {
    Io(String, std::io::Error),
    /// Not a readable safetensors file (truncated, bad header, wrong dtype…).
    Corrupt(String),
    /// card.json is unreadable or inconsistent.
    Card(String),
    MissingTensor(String),
    Shape {
        name: String,
        expected: Vec<usize>,
        found: Vec<usize>,
    },
    /// An observation of the wrong length was passed to [`Policy::try_act`].
    ObsDim {
        expected: usize,
        found: usize,
    },
    /// The weights hold a different network than the card describes.
    Mismatch(String),
}

impl std::fmt::Display for NetError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NetError::Io(p, e) => write!(f, "{p}: {e}"),
            NetError::Corrupt(m) => write!(f, "corrupted weights file: {m}"),
            NetError::Card(m) => write!(f, "invalid model card: {m}"),
            NetError::MissingTensor(n) => write!(f, "weights file has no tensor {n:?}"),
            NetError::Shape {
                name,
                expected,
                found,
            } => {
                write!(
                    f,
                    "tensor {name:?} has shape {found:?}, the card implies {expected:?}"
                )
            }
            NetError::Mismatch(m) => write!(f, "card and weights disagree: {m}"),
            NetError::ObsDim { expected, found } => {
                write!(
                    f,
                    "observation has {found} entries, the policy expects {expected}"
                )
            }
        }
    }
}

impl std::error::Error for NetError {}

enum Body {
    Mlp {
        actor: Mlp,
        ws: MlpWork,
    },
    Lstm {
        lstm: Lstm,
        head: Mlp,
        h: Vec<f32>,
        c: Vec<f32>,
        lws: LstmStepWork,
        ws: MlpWork,
    },
}

/// A trained policy ready for inference: deterministic (mean) actions, clipped to [−1, 1] like
/// the training env received them. Holds its recurrent state; call [`Policy::reset`] at the
/// start of every episode.
pub struct Policy {
    card: ModelCard,
    body: Body,
}

impl Policy {
    /// Loads `dir/card.json` and `dir/model.safetensors`.
    pub fn load(dir: &Path) -> Result<Self, NetError> {
        let card_path = dir.join(CARD_FILE);
        let text = std::fs::read_to_string(&card_path)
            .map_err(|e| NetError::Io(card_path.display().to_string(), e))?;
        let card = ModelCard::from_json(&text).map_err(|e| match e {
            NetError::Card(m) => NetError::Card(format!("{}: {m}", card_path.display())),
            other => other,
        })?;
        let tensors = Tensors::load(&dir.join(WEIGHTS_FILE))?;
        Self::from_parts(card, &tensors)
    }

    /// Builds the actor described by `card` from `tensors`, checking every shape.
    pub fn from_parts(card: ModelCard, tensors: &Tensors) -> Result<Self, NetError> {
        card.validate()?;
        let actor = io::get_mlp(tensors, ACTOR, &card.actor_sizes())?;
        let body = match card.arch {
            Arch::Mlp => Body::Mlp {
                actor,
                ws: MlpWork::default(),
            },
            Arch::Lstm => {
                let hd = card.lstm_hidden.unwrap_or(0);
                let lstm = io::get_lstm(tensors, ACTOR_LSTM, card.obs_dim, hd)?;
                Body::Lstm {
                    lstm,
                    head: actor,
                    h: vec![0.0; hd],
                    c: vec![0.0; hd],
                    lws: LstmStepWork::default(),
                    ws: MlpWork::default(),
                }
            }
        };
        Ok(Policy { card, body })
    }

    pub fn card(&self) -> &ModelCard {
        &self.card
    }

    /// Zeroes the recurrent state (a new episode). A no-op for an MLP.
    pub fn reset(&mut self) {
        if let Body::Lstm { h, c, .. } = &mut self.body {
            h.fill(0.0);
            c.fill(0.0);
        }
    }

    /// The deterministic action for `obs`, or an error if `obs` has the wrong length.
    pub fn try_act(&mut self, obs: &[f32]) -> Result<Vec<f32>, NetError> {
        if obs.len() != self.card.obs_dim {
            return Err(NetError::ObsDim {
                expected: self.card.obs_dim,
                found: obs.len(),
            });
        }
        let mean = match &mut self.body {
            Body::Mlp { actor, ws } => actor.forward(obs, 1, ws),
            Body::Lstm {
                lstm,
                head,
                h,
                c,
                lws,
                ws,
            } => {
                lstm.step(obs, 1, h, c, lws);
                head.forward(h, 1, ws)
            }
        };
        Ok(mean.iter().map(|a| a.clamp(-1.0, 1.0)).collect())
    }

    /// The deterministic action for `obs`. An observation of the wrong length yields the zero
    /// action (hold position) instead of a panic; use [`Policy::try_act`] to see the error.
    pub fn act(&mut self, obs: &[f32]) -> Vec<f32> {
        self.try_act(obs)
            .unwrap_or_else(|_| vec![0.0; self.card.act_dim])
    }
}

/// Writes a model directory (`card.json`, `model.safetensors`), creating `dir` if needed.
pub fn save_model(dir: &Path, card: &ModelCard, tensors: &Tensors) -> Result<(), NetError> {
    card.validate()?;
    std::fs::create_dir_all(dir).map_err(|e| NetError::Io(dir.display().to_string(), e))?;
    tensors.save(&dir.join(WEIGHTS_FILE))?;
    io::write_atomic(&dir.join(CARD_FILE), card.to_json().as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(arch: Arch) -> (ModelCard, Tensors) {
        let lstm_hidden = (arch == Arch::Lstm).then_some(6);
        let card = ModelCard::new("test", arch, 5, 2, &[8, 8], lstm_hidden);
        let mut actor = Mlp::new(&card.actor_sizes());
        for (i, p) in actor.params_mut().iter_mut().enumerate() {
            *p = ((i * 7919) % 13) as f32 / 13.0 - 0.5;
        }
        let mut t = Tensors::new();
        io::put_mlp(&mut t, ACTOR, &actor);
        if let Some(h) = lstm_hidden {
            let mut l = Lstm::new(5, h);
            for (i, p) in l.params_mut().iter_mut().enumerate() {
                *p = ((i * 104729) % 17) as f32 / 17.0 - 0.5;
            }
            io::put_lstm(&mut t, ACTOR_LSTM, &l);
        }
        t.insert(LOG_STD, vec![2], vec![0.0, 0.0]);
        (card, t)
    }

    fn tmpdir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("marq-net-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn save_load_round_trip_gives_identical_actions() {
        for arch in [Arch::Mlp, Arch::Lstm] {
            let (card, t) = model(arch);
            let dir = tmpdir(&format!("{arch:?}"));
            save_model(&dir, &card, &t).unwrap();
            let mut a = Policy::from_parts(card, &t).unwrap();
            let mut b = Policy::load(&dir).unwrap();
            for k in 0..5 {
                let obs: Vec<f32> = (0..5).map(|i| ((i + k) as f32 * 0.3).sin()).collect();
                let (x, y) = (a.act(&obs), b.act(&obs));
                assert_eq!(x, y);
                assert!(x.iter().all(|v| v.abs() <= 1.0));
            }
            // Recurrent state matters and reset clears it.
            b.reset();
            a.reset();
            assert_eq!(a.act(&[0.1; 5]), b.act(&[0.1; 5]));
            std::fs::remove_dir_all(&dir).unwrap();
        }
    }

    #[test]
    fn lstm_policy_remembers_and_reset_forgets() {
        let (card, t) = model(Arch::Lstm);
        let mut p = Policy::from_parts(card, &t).unwrap();
        let first = p.act(&[0.5; 5]);
        let second = p.act(&[0.5; 5]);
        assert_ne!(first, second);
        p.reset();
        assert_eq!(p.act(&[0.5; 5]), first);
    }

    #[test]
    fn bad_inputs_are_errors_not_panics() {
        let (card, t) = model(Arch::Mlp);
        let dir = tmpdir("bad");
        save_model(&dir, &card, &t).unwrap();
        let w = dir.join(WEIGHTS_FILE);
        let good = std::fs::read(&w).unwrap();

        // Wrong observation length.
        let mut p = Policy::load(&dir).unwrap();
        assert!(matches!(
            p.try_act(&[0.0; 4]),
            Err(NetError::ObsDim {
                expected: 5,
                found: 4
            })
        ));
        assert_eq!(p.act(&[0.0; 4]), vec![0.0, 0.0]);

        // Truncated, garbage and empty weights files.
        for bytes in [
            &good[..good.len() / 2],
            &b"not a safetensors file at all"[..],
            &[][..],
            &good[..7],
        ] {
            std::fs::write(&w, bytes).unwrap();
            assert!(
                matches!(Policy::load(&dir), Err(NetError::Corrupt(_))),
                "{} bytes",
                bytes.len()
            );
        }
        std::fs::write(&w, &good).unwrap();

        // Card and weights disagree.
        let mut wrong = card.clone();
        wrong.obs_dim = 6;
        assert!(matches!(
            Policy::from_parts(wrong, &t),
            Err(NetError::Shape { .. })
        ));
        let mut wrong = card.clone();
        wrong.hidden = vec![8];
        assert!(matches!(
            Policy::from_parts(wrong, &t),
            Err(NetError::Shape { .. })
        ));
        let mut wrong = card.clone();
        wrong.hidden = vec![8, 8, 8];
        assert!(matches!(
            Policy::from_parts(wrong, &t),
            Err(NetError::Shape { .. })
        ));
        let mut wrong = card.clone();
        wrong.act_dim = 8;
        wrong.hidden = vec![8];
        assert!(matches!(
            Policy::from_parts(wrong, &t),
            Err(NetError::Mismatch(_))
        ));
        let lstm_card = ModelCard::new("x", Arch::Lstm, 5, 2, &[8, 8], Some(6));
        assert!(Policy::from_parts(lstm_card, &t).is_err());

        // Missing tensor, wrong dtype, broken card, missing files.
        let mut t2 = Tensors::new();
        t2.insert("actor.0.weight", vec![8, 5], vec![0.0; 40]);
        assert!(matches!(
            Policy::from_parts(card.clone(), &t2),
            Err(NetError::MissingTensor(_))
        ));
        std::fs::write(dir.join(CARD_FILE), "{ nope").unwrap();
        assert!(matches!(Policy::load(&dir), Err(NetError::Card(_))));
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(matches!(Policy::load(&dir), Err(NetError::Io(..))));
    }

    #[test]
    fn non_f32_tensor_is_rejected() {
        let data = [0u8; 8];
        let v =
            safetensors::tensor::TensorView::new(safetensors::Dtype::F64, vec![1], &data).unwrap();
        let bytes = safetensors::serialize(vec![("actor.0.weight", v)], None).unwrap();
        assert!(matches!(
            Tensors::from_bytes(&bytes),
            Err(NetError::Corrupt(_))
        ));
    }
}
