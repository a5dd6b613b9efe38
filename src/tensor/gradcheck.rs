//! Finite-difference gradient checks (PyTorch `gradcheck` style), public so
//! that `nn` tests use them too.
//!
//! The loss is rebuilt on a fresh `Tape<f64>` for every perturbed input.
//! Stop-gradients are honoured: on perturbed passes every `detach` returns the
//! value it had in the unperturbed pass, so a loss with `detach` is checked
//! against the derivative it claims (detached values held constant).

use super::{Array, Op, Tape, Var};
use std::collections::BTreeSet;
use std::sync::{Arc, Mutex};

/// Central-difference step.
pub const EPS: f64 = 1e-6;
/// Absolute tolerance.
pub const ATOL: f64 = 1e-5;
/// Relative tolerance (to the numeric value).
pub const RTOL: f64 = 1e-3;

static CHECKED: Mutex<BTreeSet<&'static str>> = Mutex::new(BTreeSet::new());

/// Checks the tape's gradient of the scalar loss `f(tape, leaves)` against
/// central differences with [`EPS`], passing when
/// `|analytic − numeric| ≤ ATOL + RTOL·|numeric|` for every element of every
/// input. `f` must build the same graph for any input values. On success the
/// op kinds of the graph are added to [`op_kinds_checked`]. Returns `Err`
/// naming the input index, element, analytic and numeric values on mismatch.
pub fn check_gradients(
    f: impl Fn(&mut Tape<f64>, &[Var]) -> Var,
    inputs: &[Array<f64>],
) -> Result<(), String> {
    let mut work: Vec<Array<f64>> = inputs
        .iter()
        .map(|x| x.as_standard_layout().into_owned())
        .collect();
    let mut tape = Tape::new();
    let vars: Vec<Var> = work.iter().map(|x| tape.leaf(x.clone())).collect();
    let loss = f(&mut tape, &vars);
    if tape.value(loss).len() != 1 {
        return Err(format!(
            "loss must have one element, has shape {:?}",
            tape.shape(loss)
        ));
    }
    let base = tape.scalar(loss);
    if !base.is_finite() {
        return Err(format!("loss is not finite: {base}"));
    }
    let grads = tape.backward(loss);
    let analytic: Vec<Array<f64>> = vars
        .iter()
        .zip(&work)
        .map(|(&v, x)| {
            grads
                .get(v)
                .cloned()
                .unwrap_or_else(|| Array::zeros(x.raw_dim()))
        })
        .collect();
    let kinds: BTreeSet<&'static str> = tape.nodes.iter().map(|n| n.op.kind()).collect();
    let frozen: Vec<Array<f64>> = tape
        .nodes
        .iter()
        .filter(|n| matches!(n.op, Op::Detach { .. }))
        .map(|n| n.value.clone())
        .collect();
    let frozen = Arc::new(frozen);

    let eval = |tape: &mut Tape<f64>, work: &[Array<f64>]| -> f64 {
        tape.clear();
        tape.frozen_detach = Some(frozen.clone());
        let vars: Vec<Var> = work.iter().map(|x| tape.leaf(x.clone())).collect();
        let l = f(tape, &vars);
        tape.scalar(l)
    };
    for i in 0..work.len() {
        if analytic[i].shape() != work[i].shape() {
            return Err(format!(
                "input {i}: gradient shape {:?} != {:?}",
                analytic[i].shape(),
                work[i].shape()
            ));
        }
        let an = analytic[i].as_standard_layout().into_owned();
        let an = an.as_slice().expect("standard layout");
        for (j, &a) in an.iter().enumerate() {
            let x0 = work[i].as_slice().expect("standard layout")[j];
            work[i].as_slice_mut().expect("standard layout")[j] = x0 + EPS;
            let lp = eval(&mut tape, &work);
            work[i].as_slice_mut().expect("standard layout")[j] = x0 - EPS;
            let lm = eval(&mut tape, &work);
            work[i].as_slice_mut().expect("standard layout")[j] = x0;
            let numeric = (lp - lm) / (2.0 * EPS);
            let ok = (a - numeric).abs() <= ATOL + RTOL * numeric.abs();
            if !ok {
                return Err(format!(
                    "input {i} element {:?} (shape {:?}): analytic {a:.8e}, numeric {numeric:.8e}; ops {:?}",
                    unravel(j, work[i].shape()),
                    work[i].shape(),
                    kinds
                ));
            }
        }
    }
    CHECKED
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .extend(kinds);
    Ok(())
}

/// Op kinds of every graph that passed [`check_gradients`] in this process.
pub fn op_kinds_checked() -> BTreeSet<&'static str> {
    CHECKED.lock().unwrap_or_else(|e| e.into_inner()).clone()
}

/// Row-major multi-index of flat index `j`.
fn unravel(mut j: usize, shape: &[usize]) -> Vec<usize> {
    let mut idx = vec![0; shape.len()];
    for (d, &n) in shape.iter().enumerate().rev() {
        idx[d] = j % n;
        j /= n;
    }
    idx
}
