//! The weights file: named f32 tensors in safetensors format, and the conventions that put an
//! [`Mlp`] or [`Lstm`] into it and take it out again (`{prefix}.{layer}.weight`, PyTorch LSTM
//! names). The trainer writes through these functions and [`super::Policy`] reads through them,
//! so both sides use one layout. Every malformed input becomes a [`NetError`].

use super::{Lstm, Mlp, NetError};
use safetensors::{tensor::TensorView, Dtype, SafeTensors};
use std::collections::BTreeMap;
use std::path::Path;

/// A set of named f32 tensors plus string metadata, as stored in one `.safetensors` file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tensors {
    map: BTreeMap<String, (Vec<usize>, Vec<f32>)>,
    pub metadata: BTreeMap<String, String>,
}

impl Tensors {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn insert(&mut self, name: impl Into<String>, shape: Vec<usize>, data: Vec<f32>) {
        debug_assert_eq!(shape.iter().product::<usize>(), data.len());
        self.map.insert(name.into(), (shape, data));
    }

    pub fn get(&self, name: &str) -> Option<(&[usize], &[f32])> {
        self.map
            .get(name)
            .map(|(s, d)| (s.as_slice(), d.as_slice()))
    }

    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.map.keys().map(String::as_str)
    }

    pub fn len(&self) -> usize {
        self.map.len()
    }

    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }

    /// The tensor `name`, which must have exactly `shape`.
    pub fn expect(&self, name: &str, shape: &[usize]) -> Result<&[f32], NetError> {
        let (s, d) = self
            .get(name)
            .ok_or_else(|| NetError::MissingTensor(name.to_string()))?;
        if s != shape {
            return Err(NetError::Shape {
                name: name.to_string(),
                expected: shape.to_vec(),
                found: s.to_vec(),
            });
        }
        Ok(d)
    }

    pub fn to_bytes(&self) -> Result<Vec<u8>, NetError> {
        let bytes: Vec<(String, Vec<usize>, Vec<u8>)> = self
            .map
            .iter()
            .map(|(n, (s, d))| {
                (
                    n.clone(),
                    s.clone(),
                    d.iter().flat_map(|v| v.to_le_bytes()).collect(),
                )
            })
            .collect();
        let views = bytes
            .iter()
            .map(|(n, s, b)| Ok((n.as_str(), TensorView::new(Dtype::F32, s.clone(), b)?)))
            .collect::<Result<Vec<_>, safetensors::SafeTensorError>>()
            .map_err(|e| NetError::Corrupt(format!("cannot encode tensors: {e}")))?;
        let meta = (!self.metadata.is_empty()).then(|| self.metadata.clone().into_iter().collect());
        safetensors::serialize(views, meta)
            .map_err(|e| NetError::Corrupt(format!("cannot encode tensors: {e}")))
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<Self, NetError> {
        let st = SafeTensors::deserialize(bytes).map_err(|e| NetError::Corrupt(e.to_string()))?;
        let (_, meta) =
            SafeTensors::read_metadata(bytes).map_err(|e| NetError::Corrupt(e.to_string()))?;
        let mut t = Tensors::new();
        if let Some(m) = meta.metadata() {
            t.metadata = m.clone().into_iter().collect();
        }
        for name in st.names() {
            let v = st
                .tensor(name)
                .map_err(|e| NetError::Corrupt(e.to_string()))?;
            if v.dtype() != Dtype::F32 {
                return Err(NetError::Corrupt(format!(
                    "tensor {name} is {:?}, expected F32",
                    v.dtype()
                )));
            }
            let data: Vec<f32> = v
                .data()
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            t.insert(name, v.shape().to_vec(), data);
        }
        Ok(t)
    }

    pub fn save(&self, path: &Path) -> Result<(), NetError> {
        write_atomic(path, &self.to_bytes()?)
    }

    pub fn load(path: &Path) -> Result<Self, NetError> {
        let bytes = std::fs::read(path).map_err(|e| NetError::Io(path.display().to_string(), e))?;
        Self::from_bytes(&bytes).map_err(|e| match e {
            NetError::Corrupt(m) => NetError::Corrupt(format!("{}: {m}", path.display())),
            other => other,
        })
    }
}

/// Writes via a temporary file and a rename, so a crash never leaves half a model behind.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), NetError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(|e| NetError::Io(tmp.display().to_string(), e))?;
    std::fs::rename(&tmp, path).map_err(|e| NetError::Io(path.display().to_string(), e))
}

pub fn put_mlp(t: &mut Tensors, prefix: &str, m: &Mlp) {
    for (name, shape, r) in m.tensor_layout() {
        t.insert(format!("{prefix}.{name}"), shape, m.params()[r].to_vec());
    }
}

/// Reads an MLP of widths `sizes` stored under `prefix`.
pub fn get_mlp(t: &Tensors, prefix: &str, sizes: &[usize]) -> Result<Mlp, NetError> {
    let mut m = Mlp::new(sizes);
    for (name, shape, r) in m.tensor_layout() {
        let d = t.expect(&format!("{prefix}.{name}"), &shape)?;
        m.params_mut()[r].copy_from_slice(d);
    }
    let extra = format!("{prefix}.{}.weight", m.n_layers());
    if t.get(&extra).is_some() {
        return Err(NetError::Mismatch(format!(
            "{extra} exists but the card implies {} layers",
            m.n_layers()
        )));
    }
    Ok(m)
}

pub fn put_lstm(t: &mut Tensors, prefix: &str, l: &Lstm) {
    for (name, shape, r) in l.tensor_layout() {
        t.insert(format!("{prefix}.{name}"), shape, l.params()[r].to_vec());
    }
}

pub fn get_lstm(t: &Tensors, prefix: &str, input: usize, hidden: usize) -> Result<Lstm, NetError> {
    let mut l = Lstm::new(input, hidden);
    for (name, shape, r) in l.tensor_layout() {
        let d = t.expect(&format!("{prefix}.{name}"), &shape)?;
        l.params_mut()[r].copy_from_slice(d);
    }
    Ok(l)
}
