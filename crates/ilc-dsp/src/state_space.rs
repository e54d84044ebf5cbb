//! Discrete state-space models `x[t+1] = A x[t] + B u[t]`, `y[t] = C x[t] + D u[t]`, realised
//! from transfer operators (delays included), SISO or as a MIMO matrix of operators.
//!
//! Over one trial the model starts from rest (`x[0] = 0`), so its response equals the operator's
//! finite-trial [`TransferOperator::apply`] and the lifted matrix of [`crate::lifted_matrix`]:
//! what the Riccati form of norm-optimal ILC needs to reach the lifted optimum in O(N).

use crate::{DspError, TransferOperator};
use nalgebra::{DMatrix, DVector};

/// A discrete LTI model with `n` states, `m` inputs and `p` outputs, one sample per step.
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
}

impl StateSpace {
    /// A model from its matrices: `A` n×n, `B` n×m, `C` p×n, `D` p×m, all finite.
    pub fn new(a: DMatrix<f64>, b: DMatrix<f64>, c: DMatrix<f64>, d: DMatrix<f64>) -> Result<Self, DspError> {
        let (n, m, p) = (a.nrows(), b.ncols(), c.nrows());
        let shapes = [
            ("A", a.shape(), (n, n)),
            ("B", b.shape(), (n, m)),
            ("C", c.shape(), (p, n)),
            ("D", d.shape(), (p, m)),
        ];
        for (name, got, want) in shapes {
            if got != want {
                return Err(DspError::BadStateSpace {
                    reason: format!(
                        "{name} is {}×{}, a model with {n} states, {m} inputs and {p} outputs needs {}×{}",
                        got.0, got.1, want.0, want.1
                    ),
                });
            }
        }
        for (name, mat) in [("A", &a), ("B", &b), ("C", &c), ("D", &d)] {
            if let Some(i) = mat.iter().position(|v| !v.is_finite()) {
                return Err(DspError::BadStateSpace {
                    reason: format!(
                        "{name}[{}, {}] = {} is not finite",
                        i % mat.nrows(),
                        i / mat.nrows(),
                        mat[i]
                    ),
                });
            }
        }
        Ok(Self { a, b, c, d })
    }

    /// The observer canonical realisation of a causal or delayed SISO operator
    /// `q^shift · B(q⁻¹)/A(q⁻¹)`, `shift ≤ 0`: the delay becomes leading zeros of the numerator,
    /// so `q⁻⁵ · 0.03/(1 − 0.97 q⁻¹)` (eq. 20) has 5 states. The states are those of the
    /// direct-form-II-transposed recursion `lfilter` runs, so the two agree to rounding.
    ///
    /// An advance (`shift > 0`) has no causal realisation and is refused.
    pub fn from_operator(op: &TransferOperator) -> Result<Self, DspError> {
        if op.shift() > 0 {
            return Err(DspError::BadStateSpace {
                reason: format!(
                    "q^{} is a non-causal advance; only causal or delayed operators have a state-space model",
                    op.shift()
                ),
            });
        }
        let delay = op.shift().unsigned_abs() as usize;
        let mut num: Vec<f64> = std::iter::repeat_n(0.0, delay).chain(op.b().iter().copied()).collect();
        let mut den = op.a().to_vec();
        trim_trailing_zeros(&mut num);
        trim_trailing_zeros(&mut den);
        let len = num.len().max(den.len()).max(1);
        num.resize(len, 0.0);
        den.resize(len, 0.0);
        let n = len - 1;
        let b0 = num[0];
        let a = DMatrix::from_fn(n, n, |i, j| {
            if j == 0 {
                -den[i + 1]
            } else if j == i + 1 {
                1.0
            } else {
                0.0
            }
        });
        let b = DMatrix::from_fn(n, 1, |i, _| num[i + 1] - den[i + 1] * b0);
        let c = DMatrix::from_fn(1, n, |_, j| f64::from(u8::from(j == 0)));
        let d = DMatrix::from_element(1, 1, b0);
        Self::new(a, b, c, d)
    }

    /// A coupled MIMO model from a `p × m` matrix of SISO operators: `blocks[i][j]` maps input
    /// `j` to output `i`. Each block keeps its own states (the realisation is not minimal, but
    /// it is exact).
    pub fn from_blocks(blocks: &[Vec<TransferOperator>]) -> Result<Self, DspError> {
        let p = blocks.len();
        let m = blocks.first().map_or(0, Vec::len);
        if p == 0 || m == 0 || blocks.iter().any(|row| row.len() != m) {
            return Err(DspError::BadStateSpace {
                reason: "a MIMO model needs a non-empty matrix of operators with rows of equal length".into(),
            });
        }
        let parts: Vec<Vec<Self>> = blocks
            .iter()
            .map(|row| row.iter().map(Self::from_operator).collect::<Result<_, _>>())
            .collect::<Result<_, _>>()?;
        let n: usize = parts.iter().flatten().map(Self::states).sum();
        let (mut a, mut b, mut c, mut d) = (
            DMatrix::zeros(n, n),
            DMatrix::zeros(n, m),
            DMatrix::zeros(p, n),
            DMatrix::zeros(p, m),
        );
        let mut at = 0;
        for (i, row) in parts.iter().enumerate() {
            for (j, s) in row.iter().enumerate() {
                let k = s.states();
                a.view_mut((at, at), (k, k)).copy_from(&s.a);
                b.view_mut((at, j), (k, 1)).copy_from(&s.b);
                c.view_mut((i, at), (1, k)).copy_from(&s.c);
                d[(i, j)] = s.d[(0, 0)];
                at += k;
            }
        }
        Self::new(a, b, c, d)
    }

    /// The same model in coordinates where `A` is a contraction: `x' = Lᵀ x` with `P = L Lᵀ` the
    /// solution of `AᵀPA − P = −I`, so `A'ᵀA' = I − L⁻¹L⁻ᵀ` and `‖A'‖₂ = (1 − 1/λmax(P))^½ < 1`
    /// (to rounding, where `P` spans many decades). The input–output response is unchanged (to
    /// rounding); the powers `A'^k` can no longer grow.
    ///
    /// Why: a canonical realisation of a model with clustered poles near 1 (an identified
    /// flexible axis at 250 Hz) has `‖A^k‖` up to ~10⁵ over a trial, and a solver that carries
    /// the dynamics as constraints (the constrained ILC QP) loses those digits. Refused when `A`
    /// is not stable (spectral radius ≥ 1: no such `P`).
    pub fn contractive(&self) -> Result<Self, DspError> {
        let n = self.states();
        if n == 0 {
            return Ok(self.clone());
        }
        // P = Σ_k (Aᵀ)^k A^k by doubling: P ← P + A_jᵀ P A_j, A_j ← A_j².
        let mut p = DMatrix::<f64>::identity(n, n);
        let mut aj = self.a.clone();
        let mut converged = false;
        for _ in 0..64 {
            let add = aj.transpose() * &p * &aj;
            let done = add.amax() <= f64::EPSILON * p.amax();
            p += add;
            if !p.iter().all(|v| v.is_finite()) {
                break;
            }
            if done {
                converged = true;
                break;
            }
            aj = &aj * &aj;
        }
        let unstable = || DspError::BadStateSpace {
            reason: "A is not stable (spectral radius ≥ 1): no contractive coordinates exist".into(),
        };
        if !converged {
            return Err(unstable());
        }
        let p = (&p + p.transpose()) * 0.5;
        let l = nalgebra::Cholesky::new(p).ok_or_else(unstable)?.unpack();
        let lt = l.transpose();
        // A' = Lᵀ A L⁻ᵀ, B' = Lᵀ B, C' = C L⁻ᵀ (solves instead of an explicit inverse).
        let la = &lt * &self.a;
        let a = l
            .solve_lower_triangular(&la.transpose())
            .ok_or_else(unstable)?
            .transpose();
        let c = l
            .solve_lower_triangular(&self.c.transpose())
            .ok_or_else(unstable)?
            .transpose();
        Self::new(a, &lt * &self.b, c, self.d.clone())
    }

    /// Number of states `n`.
    pub fn states(&self) -> usize {
        self.a.nrows()
    }

    /// Number of inputs `m`.
    pub fn inputs(&self) -> usize {
        self.b.ncols()
    }

    /// Number of outputs `p`.
    pub fn outputs(&self) -> usize {
        self.c.nrows()
    }

    /// `A`, n×n.
    pub fn a(&self) -> &DMatrix<f64> {
        &self.a
    }

    /// `B`, n×m.
    pub fn b(&self) -> &DMatrix<f64> {
        &self.b
    }

    /// `C`, p×n.
    pub fn c(&self) -> &DMatrix<f64> {
        &self.c
    }

    /// `D`, p×m.
    pub fn d(&self) -> &DMatrix<f64> {
        &self.d
    }

    /// The response from rest to `inputs` (`m` channels of equal length N): `p` channels of N
    /// samples.
    pub fn simulate(&self, inputs: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, DspError> {
        let m = self.inputs();
        if inputs.len() != m {
            return Err(DspError::BadStateSpace {
                reason: format!("{} input channels for a model with {m} inputs", inputs.len()),
            });
        }
        let len = inputs.first().map_or(0, Vec::len);
        if let Some(bad) = inputs.iter().find(|c| c.len() != len) {
            return Err(DspError::LengthMismatch {
                input: len,
                output: bad.len(),
            });
        }
        let mut x = DVector::zeros(self.states());
        let mut out = vec![vec![0.0; len]; self.outputs()];
        let mut u = DVector::zeros(m);
        for t in 0..len {
            for (j, ch) in inputs.iter().enumerate() {
                u[j] = ch[t];
            }
            let y = &self.c * &x + &self.d * &u;
            for (i, ch) in out.iter_mut().enumerate() {
                ch[t] = y[i];
            }
            x = &self.a * &x + &self.b * &u;
        }
        Ok(out)
    }
}

fn trim_trailing_zeros(c: &mut Vec<f64>) {
    while c.len() > 1 && c.last() == Some(&0.0) {
        c.pop();
    }
}
