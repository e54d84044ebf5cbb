//! Closed-form kinematics of the Gantry-Tau: three carts on parallel X guideways, each driving a
//! cluster of parallel links reduced to one equivalent link (GANTRY_TAU_MODEL.md).

use ilc_core::{Kinematics, KinematicsError};
use nalgebra::{DMatrix, DVector, Matrix2, Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// One link cluster reduced to its equivalent link.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cluster {
    /// `r_i` = track point + cart attachment − plate attachment, m (world frame, Z up).
    pub offset: [f64; 3],
    /// Equivalent link length `L_i`, m.
    pub length: f64,
    /// Assembly branch `s_i`: +1 puts the cart at smaller x than the tool, −1 at larger x.
    #[serde(default = "plus_one")]
    pub branch: f64,
}

fn plus_one() -> f64 {
    1.0
}

impl Cluster {
    fn r(&self) -> Vector3<f64> {
        Vector3::from(self.offset)
    }
}

/// Distances to the two kinds of singularity at one configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SingularityMargins {
    /// `min_i |D_ix| / L_i` (the sine-like measure of how far each link is from perpendicular to
    /// its track): 0 at a serial singularity, where a cart cannot move the tool.
    pub serial: f64,
    /// `|det[D_1 D_2 D_3]| / (L_1 L_2 L_3)`: 0 at a parallel singularity, where the tool can
    /// move with the carts locked.
    pub parallel: f64,
}

/// Gantry-Tau kinematics: cart positions `q` (m along X) ↔ tool point `p` (m).
///
/// Constraint per cluster: `‖p − r_i − q_i e_x‖ = L_i`. Inverse: `q_i = d_x − s_i √(L_i² − d_y²
/// − d_z²)` with `d = p − r_i`. Forward: intersection of three spheres, solved in closed form.
#[derive(Debug, Clone, PartialEq)]
pub struct GantryTauKinematics {
    clusters: [Cluster; 3],
    /// `M = [[r2y − r1y, r2z − r1z], [r3y − r1y, r3z − r1z]]⁻¹`, constant.
    m_inv: Matrix2<f64>,
}

impl GantryTauKinematics {
    /// Builds the model; errors if the tracks are coplanar (no forward solution exists) or a
    /// length is not positive.
    pub fn new(clusters: [Cluster; 3]) -> Result<Self, KinematicsError> {
        for (i, c) in clusters.iter().enumerate() {
            if !(c.length.is_finite() && c.length > 0.0) || c.offset.iter().any(|v| !v.is_finite()) {
                return Err(KinematicsError::NoAssembly {
                    reason: format!("cluster {} has a non-positive or non-finite length or offset", i + 1),
                });
            }
            if c.branch != 1.0 && c.branch != -1.0 {
                return Err(KinematicsError::NoAssembly {
                    reason: format!("cluster {} branch must be +1 or -1, got {}", i + 1, c.branch),
                });
            }
        }
        let [r1, r2, r3] = clusters.map(|c| c.r());
        let m = Matrix2::new(r2.y - r1.y, r2.z - r1.z, r3.y - r1.y, r3.z - r1.z);
        let scale = [r1, r2, r3].iter().map(|r| r.norm()).fold(1.0, f64::max);
        let m_inv = m
            .try_inverse()
            .filter(|_| m.determinant().abs() > 1e-9 * scale * scale)
            .ok_or(KinematicsError::Singular {
                which: "coplanar tracks",
                measure: m.determinant(),
            })?;
        Ok(Self { clusters, m_inv })
    }

    /// The clusters.
    pub fn clusters(&self) -> &[Cluster; 3] {
        &self.clusters
    }

    /// Cart positions (m) that put the tool at `p`.
    pub fn inverse3(&self, p: &Vector3<f64>) -> Result<Vector3<f64>, KinematicsError> {
        if p.iter().any(|v| !v.is_finite()) {
            return Err(KinematicsError::NonFinite);
        }
        let mut q = Vector3::zeros();
        for (i, c) in self.clusters.iter().enumerate() {
            let d = p - c.r();
            let radicand = c.length * c.length - d.y * d.y - d.z * d.z;
            if radicand < 0.0 {
                let short_by = (d.y * d.y + d.z * d.z).sqrt() - c.length;
                return Err(KinematicsError::Unreachable {
                    x: p.x,
                    y: p.y,
                    z: p.z,
                    chain: i + 1,
                    reason: format!("the link is {:.3} mm too short", short_by * 1e3),
                });
            }
            q[i] = d.x - c.branch * radicand.sqrt();
        }
        Ok(q)
    }

    /// Tool point (m) for cart positions `q` (m), on the configured assembly branch.
    pub fn forward3(&self, q: &Vector3<f64>) -> Result<Vector3<f64>, KinematicsError> {
        if q.iter().any(|v| !v.is_finite()) {
            return Err(KinematicsError::NonFinite);
        }
        let [c1, c2, c3] = &self.clusters;
        let (r1, r2, r3) = (c1.r(), c2.r(), c3.r());
        let x = [r1.x + q[0], r2.x + q[1], r3.x + q[2]];
        let w = |xi: f64, r: &Vector3<f64>, l: f64| xi * xi + r.y * r.y + r.z * r.z - l * l;
        let (w1, w2, w3) = (
            w(x[0], &r1, c1.length),
            w(x[1], &r2, c2.length),
            w(x[2], &r3, c3.length),
        );
        // Subtracting sphere 1 from spheres 2 and 3 leaves two planes: [y; z] = A x + B.
        let a = self.m_inv * Vector2::new(-(x[1] - x[0]), -(x[2] - x[0]));
        let b = self.m_inv * Vector2::new((w2 - w1) / 2.0, (w3 - w1) / 2.0);
        let bt = b - Vector2::new(r1.y, r1.z);
        let qa = 1.0 + a.dot(&a);
        let qb = -2.0 * x[0] + 2.0 * a.dot(&bt);
        let qc = x[0] * x[0] + bt.dot(&bt) - c1.length * c1.length;
        let disc = qb * qb - 4.0 * qa * qc;
        if disc < 0.0 {
            return Err(KinematicsError::NoAssembly {
                reason: format!(
                    "cart positions ({:.6}, {:.6}, {:.6}) m: the three link spheres do not meet",
                    q[0], q[1], q[2]
                ),
            });
        }
        // Of the two intersection points keep the one on the configured branch of every cluster.
        let mut best: Option<(f64, Vector3<f64>)> = None;
        for sigma in [1.0, -1.0] {
            let px = (-qb + sigma * disc.sqrt()) / (2.0 * qa);
            let yz = a * px + b;
            let p = Vector3::new(px, yz.x, yz.y);
            let consistent = self.clusters.iter().zip(x).all(|(c, xi)| (p.x - xi) * c.branch >= 0.0);
            // On a branch tie (both roots consistent) prefer the one whose IK reproduces q best.
            if consistent {
                let err = self.inverse3(&p).map(|qq| (qq - q).norm()).unwrap_or(f64::INFINITY);
                if best.is_none_or(|(e, _)| err < e) {
                    best = Some((err, p));
                }
            }
        }
        best.map(|(_, p)| p).ok_or_else(|| KinematicsError::NoAssembly {
            reason: format!(
                "cart positions ({:.6}, {:.6}, {:.6}) m admit no assembly on the configured branches",
                q[0], q[1], q[2]
            ),
        })
    }

    /// `D_i = p − c_i`, the equivalent link vectors, for tool `p` and carts `q`.
    fn link_vectors(&self, p: &Vector3<f64>, q: &Vector3<f64>) -> [Vector3<f64>; 3] {
        std::array::from_fn(|i| p - self.clusters[i].r() - Vector3::x() * q[i])
    }

    /// `J⁻¹ = ∂q/∂p = diag(1/D_ix) [D_1ᵀ; D_2ᵀ; D_3ᵀ]` at carts `q` (its first column is all ones).
    pub fn inverse_jacobian(&self, q: &Vector3<f64>) -> Result<Matrix3<f64>, KinematicsError> {
        let p = self.forward3(q)?;
        let d = self.link_vectors(&p, q);
        let mut ji = Matrix3::zeros();
        for (i, di) in d.iter().enumerate() {
            if di.x.abs() < 1e-12 {
                return Err(KinematicsError::Singular {
                    which: "serial",
                    measure: di.x,
                });
            }
            ji.set_row(i, &(di.transpose() / di.x));
        }
        Ok(ji)
    }

    /// `J = ∂p/∂q` at carts `q`.
    pub fn jacobian3(&self, q: &Vector3<f64>) -> Result<Matrix3<f64>, KinematicsError> {
        let ji = self.inverse_jacobian(q)?;
        ji.try_inverse().ok_or(KinematicsError::Singular {
            which: "parallel",
            measure: ji.determinant(),
        })
    }

    /// Cart velocities and accelerations from tool position, velocity and acceleration:
    /// `q̇_i = D_i·ṗ / D_ix`, `q̈_i = (D_i·p̈ + ‖ṗ − q̇_i e_x‖²) / D_ix`.
    pub fn cart_rates(
        &self,
        p: &Vector3<f64>,
        v: &Vector3<f64>,
        a: &Vector3<f64>,
    ) -> Result<(Vector3<f64>, Vector3<f64>), KinematicsError> {
        let q = self.inverse3(p)?;
        let d = self.link_vectors(p, &q);
        let mut qd = Vector3::zeros();
        let mut qdd = Vector3::zeros();
        for i in 0..3 {
            if d[i].x.abs() < 1e-12 {
                return Err(KinematicsError::Singular {
                    which: "serial",
                    measure: d[i].x,
                });
            }
            qd[i] = d[i].dot(v) / d[i].x;
            let rel = v - Vector3::x() * qd[i];
            qdd[i] = (d[i].dot(a) + rel.norm_squared()) / d[i].x;
        }
        Ok((qd, qdd))
    }

    /// How far the configuration at tool `p` is from the serial and parallel singularities.
    pub fn singularity_margins(&self, p: &Vector3<f64>) -> Result<SingularityMargins, KinematicsError> {
        let q = self.inverse3(p)?;
        let d = self.link_vectors(p, &q);
        let serial = (0..3)
            .map(|i| d[i].x.abs() / self.clusters[i].length)
            .fold(f64::INFINITY, f64::min);
        let lengths: f64 = self.clusters.iter().map(|c| c.length).product();
        let parallel = Matrix3::from_columns(&d).determinant().abs() / lengths;
        Ok(SingularityMargins { serial, parallel })
    }
}

impl Kinematics for GantryTauKinematics {
    fn joint_count(&self) -> usize {
        3
    }

    fn inverse(&self, tool: &Vector3<f64>) -> Result<DVector<f64>, KinematicsError> {
        Ok(DVector::from_column_slice(self.inverse3(tool)?.as_slice()))
    }

    fn forward(&self, joints: &DVector<f64>) -> Result<Vector3<f64>, KinematicsError> {
        self.forward3(&as3(joints)?)
    }

    fn jacobian(&self, joints: &DVector<f64>) -> Result<DMatrix<f64>, KinematicsError> {
        let j = self.jacobian3(&as3(joints)?)?;
        Ok(DMatrix::from_column_slice(3, 3, j.as_slice()))
    }
}

fn as3(joints: &DVector<f64>) -> Result<Vector3<f64>, KinematicsError> {
    if joints.len() != 3 {
        return Err(KinematicsError::Dimension {
            expected: 3,
            got: joints.len(),
        });
    }
    Ok(Vector3::new(joints[0], joints[1], joints[2]))
}
