//! The one adapter between candle's custom-op traits and the kernels: every fused op is a
//! [`Kernel`] (a name, a forward over f32 slices, a backward over tensors), and [`apply`] /
//! [`apply_no_bwd`] run it as a candle `CustomOp1/2/3` by its number of inputs. The adapter
//! checks storage and layout (f32, contiguous, on the CPU) and the output length once, here.

use candle_core::{
    CpuStorage, CustomOp1, CustomOp2, CustomOp3, Layout, Shape, Storage, Tensor, bail,
};

pub(crate) type CResult<T> = candle_core::Result<T>;

/// One input of a kernel: its values (contiguous f32) and shape.
#[derive(Clone, Copy)]
pub(crate) struct In<'a> {
    /// The values, row-major.
    pub v: &'a [f32],
    /// The shape.
    pub shape: &'a Shape,
}

/// A fused op: forward on the CPU over f32 slices, backward (if it has one) as tensor ops.
pub(crate) trait Kernel: Send + Sync + 'static {
    /// The op's name in candle's graph.
    fn name(&self) -> &'static str;

    /// Output values and shape from the inputs (as many as the op was applied to).
    fn forward(&self, inputs: &[In<'_>]) -> CResult<(Vec<f32>, Shape)>;

    /// Gradients of the inputs, one entry per input (`None`: no gradient). Ops applied with
    /// [`apply_no_bwd`] never get here.
    fn backward(&self, _b: Bwd<'_>) -> CResult<Grads> {
        bail!("{}: no backward pass", self.name())
    }
}

/// What a backward pass gets: the op's inputs, its output and the gradient of the output.
pub(crate) struct Bwd<'a> {
    /// The inputs, in order.
    pub args: &'a [&'a Tensor],
    /// The output of the forward pass (unused by our ops: they keep what they need).
    #[allow(dead_code)]
    pub res: &'a Tensor,
    /// The gradient of the output.
    pub dy: &'a Tensor,
}

/// One gradient per input of an op.
pub(crate) type Grads = Vec<Option<Tensor>>;

/// Consecutive pieces of a packed gradient `packed` along `dim`, piece k `len_k` long and
/// shaped as `shape_k` (reshaped only where its shape differs, so a piece that already has it
/// stays a view): how a backward op's single output is split into the inputs' gradients.
///
/// # Errors
/// If the pieces do not fit `packed` or a piece cannot take its shape.
pub(crate) fn unpack(packed: &Tensor, dim: usize, pieces: &[(usize, &Shape)]) -> CResult<Grads> {
    let mut start = 0;
    let mut out = Vec::with_capacity(pieces.len());
    for &(len, shape) in pieces {
        let t = packed.narrow(dim, start, len)?;
        out.push(Some(if t.shape() == shape {
            t
        } else {
            t.reshape(shape)?
        }));
        start += len;
    }
    Ok(out)
}

/// `inputs` as exactly `N` inputs.
pub(crate) fn inputs<'a, 'b, const N: usize>(
    inputs: &'b [In<'a>],
    what: &str,
) -> CResult<&'b [In<'a>; N]> {
    match inputs.try_into() {
        Ok(a) => Ok(a),
        Err(_) => bail!("{what}: {} inputs, expected {N}", inputs.len()),
    }
}

/// The contiguous f32 values of a CPU storage under `l`.
fn f32_slice<'a>(s: &'a CpuStorage, l: &Layout, what: &str) -> CResult<&'a [f32]> {
    let CpuStorage::F32(v) = s else {
        bail!("{what}: the fused kernels take f32 tensors")
    };
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&v[a..b]),
        None => bail!("{what}: the fused kernels take contiguous tensors"),
    }
}

/// Runs `f` on the values of the tensors `ts` (each f32, contiguous, on the CPU): how a fused
/// op's forward stage reads its inputs before the op is built, to compute what the op and its
/// backward keep (saved activations, handed to the op at construction).
///
/// # Errors
/// If a tensor is not a contiguous f32 tensor on the CPU, or whatever `f` returns.
pub(crate) fn with_f32s<R>(
    ts: &[&Tensor],
    what: &str,
    f: impl FnOnce(&[&[f32]]) -> CResult<R>,
) -> CResult<R> {
    let guards: Vec<_> = ts.iter().map(|t| t.storage_and_layout()).collect();
    let slices = guards
        .iter()
        .map(|(s, l)| {
            let Storage::Cpu(cs) = &**s else {
                bail!("{what}: the fused kernels run on the CPU")
            };
            f32_slice(cs, l, what)
        })
        .collect::<CResult<Vec<_>>>()?;
    f(&slices)
}

/// The forward of `k` on raw candle storages.
fn run<K: Kernel>(k: &K, args: &[(&CpuStorage, &Layout)]) -> CResult<(CpuStorage, Shape)> {
    let ins = args
        .iter()
        .map(|&(s, l)| {
            Ok(In {
                v: f32_slice(s, l, k.name())?,
                shape: l.shape(),
            })
        })
        .collect::<CResult<Vec<_>>>()?;
    let (v, shape) = k.forward(&ins)?;
    if v.len() != shape.elem_count() {
        bail!("{}: {} values for shape {shape:?}", k.name(), v.len())
    }
    Ok((CpuStorage::F32(v), shape))
}

/// The backward of `k` as exactly `N` gradients.
fn grads<K: Kernel, const N: usize>(
    k: &K,
    args: [&Tensor; N],
    res: &Tensor,
    dy: &Tensor,
) -> CResult<[Option<Tensor>; N]> {
    let g = k.backward(Bwd {
        args: &args,
        res,
        dy,
    })?;
    let n = g.len();
    match g.try_into() {
        Ok(a) => Ok(a),
        Err(_) => bail!("{}: {n} gradients for {N} inputs", k.name()),
    }
}

/// A [`Kernel`] as a candle custom op.
struct Op<K>(K);

/// `CustomOpN for Op<K>` for one arity: the storages and layouts become [`In`] slices for
/// [`Kernel::forward`], the gradients of [`Kernel::backward`] a tuple of `N`.
macro_rules! custom_op {
    ($op:ident -> $ret:ty, $(($s:ident, $l:ident, $a:ident, $g:ident)),+) => {
        impl<K: Kernel> $op for Op<K> {
            fn name(&self) -> &'static str {
                self.0.name()
            }

            fn cpu_fwd(&self, $($s: &CpuStorage, $l: &Layout),+) -> CResult<(CpuStorage, Shape)> {
                run(&self.0, &[$(($s, $l)),+])
            }

            fn bwd(&self, $($a: &Tensor,)+ res: &Tensor, dy: &Tensor) -> CResult<$ret> {
                let [$($g),+] = grads(&self.0, [$($a),+], res, dy)?;
                Ok(($($g),+))
            }
        }
    };
}

custom_op!(CustomOp1 -> Option<Tensor>, (s1, l1, a1, g1));
custom_op!(
    CustomOp2 -> (Option<Tensor>, Option<Tensor>),
    (s1, l1, a1, g1),
    (s2, l2, a2, g2)
);
custom_op!(
    CustomOp3 -> (Option<Tensor>, Option<Tensor>, Option<Tensor>),
    (s1, l1, a1, g1),
    (s2, l2, a2, g2),
    (s3, l3, a3, g3)
);

/// `k` applied to `args` (1 to 3 tensors, used as given: callers make them contiguous), with
/// its backward recorded in the graph.
///
/// # Errors
/// Another number of inputs, or whatever the forward returns.
pub(crate) fn apply<K: Kernel>(k: K, args: &[&Tensor]) -> CResult<Tensor> {
    match *args {
        [a] => a.apply_op1(Op(k)),
        [a, b] => a.apply_op2(b, Op(k)),
        [a, b, c] => a.apply_op3(b, c, Op(k)),
        _ => bail!("{}: {} inputs, expected 1 to 3", k.name(), args.len()),
    }
}

/// As [`apply`], without recording a backward pass (backward ops, inference-only ops).
///
/// # Errors
/// As [`apply`].
pub(crate) fn apply_no_bwd<K: Kernel>(k: K, args: &[&Tensor]) -> CResult<Tensor> {
    let op = Op(k);
    match *args {
        [a] => a.apply_op1_no_bwd(&op),
        [a, b] => a.apply_op2_no_bwd(b, &op),
        [a, b, c] => a.apply_op3_no_bwd(b, c, &op),
        _ => bail!("{}: {} inputs, expected 1 to 3", op.0.name(), args.len()),
    }
}
