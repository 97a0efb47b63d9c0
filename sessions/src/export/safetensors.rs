//! A streaming safetensors writer: the header is laid out from the known shapes first, then each
//! tensor's rows are written in place episode by episode, so memory holds one episode at a time.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{Seek, SeekFrom, Write};

/// Element types used by the training set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Dtype {
    F32,
    I64,
    U8,
}

impl Dtype {
    pub(crate) fn name(self) -> &'static str {
        match self {
            Self::F32 => "F32",
            Self::I64 => "I64",
            Self::U8 => "U8",
        }
    }

    pub(crate) fn size(self) -> usize {
        match self {
            Self::F32 => 4,
            Self::I64 => 8,
            Self::U8 => 1,
        }
    }
}

/// One tensor of the file and where its bytes lie (relative to the start of the data).
#[derive(Debug, Clone)]
pub(crate) struct TensorSlot {
    pub(crate) name: &'static str,
    pub(crate) dtype: Dtype,
    pub(crate) shape: Vec<usize>,
    pub(crate) begin: u64,
    pub(crate) end: u64,
}

impl TensorSlot {
    /// Bytes of one row (the product of every dimension after the first).
    pub(crate) fn row_bytes(&self) -> u64 {
        (self.shape.iter().skip(1).product::<usize>() * self.dtype.size()) as u64
    }
}

/// The header and the slots of a safetensors file.
#[derive(Debug)]
pub(crate) struct Layout {
    pub(crate) header: Vec<u8>,
    pub(crate) slots: Vec<TensorSlot>,
    pub(crate) data_len: u64,
}

impl Layout {
    /// Lays tensors out in the given order (put wider types first to keep them aligned).
    pub(crate) fn new(
        tensors: &[(&'static str, Dtype, Vec<usize>)],
        metadata: &BTreeMap<String, String>,
    ) -> Self {
        let mut slots = Vec::new();
        let mut offset = 0u64;
        for (name, dtype, shape) in tensors {
            let bytes = (shape.iter().product::<usize>() * dtype.size()) as u64;
            slots.push(TensorSlot {
                name,
                dtype: *dtype,
                shape: shape.clone(),
                begin: offset,
                end: offset + bytes,
            });
            offset += bytes;
        }
        let mut json = serde_json::Map::new();
        json.insert("__metadata__".into(), serde_json::json!(metadata));
        for s in &slots {
            json.insert(
                s.name.into(),
                serde_json::json!({"dtype": s.dtype.name(), "shape": s.shape, "data_offsets": [s.begin, s.end]}),
            );
        }
        let mut header = serde_json::Value::Object(json).to_string().into_bytes();
        // Pad with spaces so the data starts 8-byte aligned.
        while !(header.len() + 8).is_multiple_of(8) {
            header.push(b' ');
        }
        Self {
            header,
            slots,
            data_len: offset,
        }
    }

    pub(crate) fn slot(&self, name: &str) -> Option<&TensorSlot> {
        self.slots.iter().find(|s| s.name == name)
    }

    /// File offset of the data.
    pub(crate) fn data_start(&self) -> u64 {
        8 + self.header.len() as u64
    }

    /// Writes the header and sizes the file.
    pub(crate) fn start(&self, file: &mut File) -> std::io::Result<()> {
        file.write_all(&(self.header.len() as u64).to_le_bytes())?;
        file.write_all(&self.header)?;
        file.set_len(self.data_start() + self.data_len)
    }

    /// Writes `bytes` at row `row` of tensor `name`.
    pub(crate) fn write_rows(
        &self,
        file: &mut File,
        name: &str,
        row: u64,
        bytes: &[u8],
    ) -> std::io::Result<()> {
        let slot = self
            .slot(name)
            .ok_or_else(|| std::io::Error::other(format!("no tensor `{name}` in the layout")))?;
        let at = slot.begin + row * slot.row_bytes();
        if at + bytes.len() as u64 > slot.end {
            return Err(std::io::Error::other(format!(
                "tensor `{name}`: {} bytes at row {row} overflow the tensor",
                bytes.len()
            )));
        }
        file.seek(SeekFrom::Start(self.data_start() + at))?;
        file.write_all(bytes)
    }
}

/// Little-endian bytes of f32 values.
pub(crate) fn f32_bytes(values: &[f32], out: &mut Vec<u8>) {
    out.clear();
    out.reserve(values.len() * 4);
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// Little-endian bytes of i64 values.
pub(crate) fn i64_bytes(values: &[i64], out: &mut Vec<u8>) {
    out.clear();
    out.reserve(values.len() * 8);
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
}
