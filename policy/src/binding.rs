//! A graph with its inputs and outputs bound once, at load, to tensors that ONNX Runtime owns
//! (IoBinding): a step writes the inputs in place, runs, and reads the outputs in place, so a
//! run allocates nothing on the Rust heap. `ort`'s `Session::run_binding` wraps every output in
//! a new value (an `Arc` per output per call); [`BoundGraph::run`] calls `RunWithBinding`
//! directly instead: the outputs are already in the bound tensors.
#![allow(unsafe_code)] // one FFI call, `run` (SAFETY below)

use std::path::Path;

use ort::AsPointer;
use ort::memory::Allocator;
use ort::session::{IoBinding, Session};
use ort::value::{Tensor, ValueType};

use crate::PolicyError;
use crate::error::one_line;

/// One bound tensor: f32 or i64 (the only element types the bundle graphs take).
enum Slot {
    F32(Tensor<f32>),
    I64(Tensor<i64>),
}

/// A session whose inputs and outputs are bound to preallocated tensors.
pub(crate) struct BoundGraph {
    // Field order is drop order: the binding is released before the session and the tensors.
    binding: IoBinding,
    session: Session,
    inputs: Vec<(String, Slot)>,
    outputs: Vec<(String, Tensor<f32>)>,
    label: &'static str,
}

fn inference(graph: &str, reason: String) -> PolicyError {
    PolicyError::Inference {
        graph: graph.to_string(),
        reason,
    }
}

fn graph_err(path: &Path, e: impl std::fmt::Display) -> PolicyError {
    PolicyError::Graph {
        path: path.to_path_buf(),
        reason: one_line(&e.to_string()),
    }
}

/// The shape the graph declares for `name` at batch 1 (a dynamic leading dimension is the
/// batch), or why it cannot be bound.
pub(crate) fn batch1_shape(dtype: &ValueType, name: &str) -> Result<Vec<usize>, String> {
    let ValueType::Tensor { shape, .. } = dtype else {
        return Err(format!("{name:?} is not a tensor"));
    };
    shape
        .iter()
        .enumerate()
        .map(|(i, &d)| match d {
            d if d >= 0 => Ok(d as usize),
            _ if i == 0 => Ok(1),
            _ => Err(format!(
                "{name:?} has a dynamic dimension {i} besides the batch"
            )),
        })
        .collect()
}

/// Values per batch row the graph declares for `name`.
pub(crate) fn declared_len(dtype: &ValueType, name: &str) -> Result<usize, String> {
    batch1_shape(dtype, name).map(|s| s.iter().product())
}

impl BoundGraph {
    /// Binds `session`: f32 and i64 inputs with their shapes at batch 1, and the f32 outputs
    /// `outputs` at the shapes a probe run gives. A name the graph lacks, an input shape that
    /// does not match the graph's, or a graph that cannot run is a load error.
    pub(crate) fn new(
        mut session: Session,
        path: &Path,
        label: &'static str,
        f32_inputs: &[(&str, Vec<usize>)],
        i64_inputs: &[(&str, Vec<usize>)],
        outputs: &[&str],
    ) -> Result<Self, PolicyError> {
        let err = |e: String| graph_err(path, e);
        let allocator = Allocator::default();
        let mut binding = session.create_binding().map_err(|e| graph_err(path, e))?;
        let mut bound_inputs = Vec::new();
        for (name, shape, is_f32) in f32_inputs
            .iter()
            .map(|(n, s)| (n, s, true))
            .chain(i64_inputs.iter().map(|(n, s)| (n, s, false)))
        {
            let outlet = session
                .inputs()
                .iter()
                .find(|i| i.name() == *name)
                .ok_or_else(|| err(format!("input {name:?} missing")))?;
            let want: usize = shape.iter().product();
            let declared = declared_len(outlet.dtype(), name).map_err(&err)?;
            if declared != want {
                return Err(err(format!(
                    "input {name:?} takes {declared} values per batch row, the bundle gives {want} ({shape:?})"
                )));
            }
            let slot = if is_f32 {
                Slot::F32(Tensor::new(&allocator, shape.clone()).map_err(|e| graph_err(path, e))?)
            } else {
                Slot::I64(Tensor::new(&allocator, shape.clone()).map_err(|e| graph_err(path, e))?)
            };
            match &slot {
                Slot::F32(t) => binding.bind_input(*name, t),
                Slot::I64(t) => binding.bind_input(*name, t),
            }
            .map_err(|e| graph_err(path, e))?;
            bound_inputs.push((name.to_string(), slot));
        }
        // Output shapes: graphs exported with a dynamic batch often declare other output
        // dimensions as unknown too, so one probe run on the (zeroed) inputs, with the outputs
        // bound to the CPU, tells their shapes at batch 1.
        for (_, slot) in &mut bound_inputs {
            match slot {
                Slot::F32(t) => t.extract_tensor_mut().1.fill(0.0),
                Slot::I64(t) => t.extract_tensor_mut().1.fill(0),
            }
        }
        for name in outputs {
            if !session.outputs().iter().any(|o| o.name() == *name) {
                return Err(err(format!("output {name:?} missing")));
            }
            binding
                .bind_output_to_device(*name, allocator.memory_info())
                .map_err(|e| graph_err(path, e))?;
        }
        let mut shapes = Vec::new();
        {
            let probe = session
                .run_binding(&binding)
                .map_err(|e| graph_err(path, format!("a run on zero inputs failed: {e}")))?;
            for name in outputs {
                let (shape, _) = probe[*name]
                    .try_extract_tensor::<f32>()
                    .map_err(|e| err(format!("output {name:?}: {e}")))?;
                shapes.push(shape.iter().map(|&d| d.max(0) as usize).collect::<Vec<_>>());
            }
        }
        binding.clear_outputs();
        let mut bound_outputs = Vec::new();
        for (name, shape) in outputs.iter().zip(shapes) {
            let mut t: Tensor<f32> =
                Tensor::new(&allocator, shape).map_err(|e| graph_err(path, e))?;
            binding
                .bind_output(*name, &mut t)
                .map_err(|e| graph_err(path, e))?;
            bound_outputs.push((name.to_string(), t));
        }
        Ok(Self {
            binding,
            session,
            inputs: bound_inputs,
            outputs: bound_outputs,
            label,
        })
    }

    fn slot(&mut self, name: &str) -> Result<&mut Slot, PolicyError> {
        let label = self.label;
        self.inputs
            .iter_mut()
            .find(|(n, _)| n == name)
            .map(|(_, s)| s)
            .ok_or_else(|| inference(label, format!("no bound input {name:?}")))
    }

    /// Copies `values` into the bound f32 input `name` (same length, checked).
    pub(crate) fn set_f32(&mut self, name: &str, values: &[f32]) -> Result<(), PolicyError> {
        let label = self.label;
        let dst = self.f32_mut(name)?;
        if dst.len() != values.len() {
            return Err(inference(
                label,
                format!("{name}: {} values, expected {}", values.len(), dst.len()),
            ));
        }
        dst.copy_from_slice(values);
        Ok(())
    }

    /// The bound f32 input `name`, to be written in place.
    pub(crate) fn f32_mut(&mut self, name: &str) -> Result<&mut [f32], PolicyError> {
        let label = self.label;
        match self.slot(name)? {
            Slot::F32(t) => Ok(t.extract_tensor_mut().1),
            Slot::I64(_) => Err(inference(label, format!("input {name:?} is int64"))),
        }
    }

    /// Writes `value` to every element of the bound i64 input `name`.
    pub(crate) fn set_i64(&mut self, name: &str, value: i64) -> Result<(), PolicyError> {
        let label = self.label;
        match self.slot(name)? {
            Slot::I64(t) => {
                t.extract_tensor_mut().1.fill(value);
                Ok(())
            }
            Slot::F32(_) => Err(inference(label, format!("input {name:?} is float"))),
        }
    }

    /// The bound output `name` after the last [`BoundGraph::run`].
    pub(crate) fn output(&self, name: &str) -> Result<&[f32], PolicyError> {
        self.outputs
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, t)| t.extract_tensor().1)
            .ok_or_else(|| inference(self.label, format!("no bound output {name:?}")))
    }

    /// Length of the bound output `name` (0 if there is none).
    pub(crate) fn output_len(&self, name: &str) -> usize {
        self.output(name).map_or(0, <[f32]>::len)
    }

    /// Runs the graph on the bound inputs, writing the bound outputs.
    pub(crate) fn run(&mut self) -> Result<(), PolicyError> {
        // SAFETY: `session` and `binding` are live ONNX Runtime objects owned by `self`; the
        // binding was created from this session, and every bound value is an ORT-allocated
        // tensor owned by `self` (and held by the binding), so all outlive the call.
        // `RunWithBinding` must not run concurrently on one session: `&mut self` rules it out.
        // A non-null status is an error that `result_from_status` takes ownership of.
        let status = unsafe {
            (ort::api().RunWithBinding)(
                self.session.ptr().cast_mut(),
                std::ptr::null(),
                self.binding.ptr(),
            )
        };
        // SAFETY: `status` was just returned by an ort-sys API.
        unsafe { ort::Error::result_from_status(status) }
            .map_err(|e| inference(self.label, one_line(&e.to_string())))
    }
}
