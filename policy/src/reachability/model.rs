//! A trained policy for the tube computations: card and weights read from disk once, then any
//! number of [`Policy`] instances built from them in memory (one per worker thread, since a policy
//! holds its own scratch buffers). The only file access of the policy-tube path.

use flight::net::{ModelCard, Policy, Tensors, CARD_FILE, WEIGHTS_FILE};
use std::path::Path;

/// A loaded model that hands out fresh policies.
#[derive(Clone, Debug)]
pub struct Model {
    pub card: ModelCard,
    tensors: Tensors,
}

impl Model {
    /// Read `dir/card.json` and `dir/model.safetensors`; check that the weights build a policy.
    pub fn load(dir: &Path) -> Result<Model, String> {
        let card_path = dir.join(CARD_FILE);
        let text = std::fs::read_to_string(&card_path).map_err(|e| {
            format!(
                "no model at {} ({e}); train one with `policy train --agent NAME --out models/NAME`",
                card_path.display()
            )
        })?;
        let card =
            ModelCard::from_json(&text).map_err(|e| format!("{}: {e}", card_path.display()))?;
        let tensors = Tensors::load(&dir.join(WEIGHTS_FILE))
            .map_err(|e| format!("{}: {e}", dir.join(WEIGHTS_FILE).display()))?;
        Policy::from_parts(card.clone(), &tensors)
            .map_err(|e| format!("{}: {e}", dir.display()))?;
        Ok(Model { card, tensors })
    }

    /// A fresh policy. `load` built one from the same parts, so this cannot fail.
    pub fn policy(&self) -> Policy {
        Policy::from_parts(self.card.clone(), &self.tensors)
            .expect("the parts were validated when the model was loaded")
    }
}
