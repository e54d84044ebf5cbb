//! Collision and stroke checks of a commanded motion, sample by sample, before a trial runs:
//! what keeps a learned input from driving real hardware into itself.

use crate::{GantryTauConfig, GantryTauKinematics};
use nalgebra::Vector3;
use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::query;
use parry3d_f64::query::details::closest_points_segment_segment_with_locations;
use parry3d_f64::shape::{Capsule, Cuboid};

/// One physical link: its cluster (1-based), index within the cluster (1-based) and offset from
/// the equivalent link (plate attachment + link offset).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Link {
    cluster: usize,
    index: usize,
    offset: Vector3<f64>,
}

/// A frame box: name, the cluster mounted on it (0 = none), pose and shape.
#[derive(Debug, Clone)]
struct FrameBox {
    name: String,
    mounted: usize,
    pose: Pose,
    cuboid: Cuboid,
}

/// The closest approaches over a checked motion.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionCheck {
    /// Smallest surface distance between links of different clusters, m.
    pub min_link_distance_m: f64,
    /// Where: sample and the two links, as `"cluster.link"` labels.
    pub min_link_pair: (usize, String, String),
    /// Smallest surface distance between a link and a frame box it is not mounted on, m.
    pub min_frame_clearance_m: f64,
    /// Where: sample, link label and box name.
    pub min_frame_pair: (usize, String, String),
}

/// Checks link-to-link distances and link-to-frame clearances with parry capsules and boxes.
#[derive(Debug, Clone)]
pub struct CollisionChecker {
    links: Vec<Link>,
    radius: f64,
    min_link: f64,
    min_frame: f64,
    frame: Vec<FrameBox>,
    offsets: [Vector3<f64>; 3],
}

fn v(p: Vector3<f64>) -> Vector {
    Vector::new(p.x, p.y, p.z)
}

impl CollisionChecker {
    /// From the `[collision]` section of a validated config and the kinematic model whose
    /// equivalent links the physical links follow.
    pub fn new(cfg: &GantryTauConfig, kinematics: &GantryTauKinematics) -> Self {
        let c = &cfg.collision;
        let links = c
            .link_offsets
            .iter()
            .enumerate()
            .flat_map(|(i, offs)| {
                let plate = Vector3::from(c.plate_attachments[i]);
                offs.iter().enumerate().map(move |(j, o)| Link {
                    cluster: i + 1,
                    index: j + 1,
                    offset: plate + Vector3::from(*o),
                })
            })
            .collect();
        let frame = c
            .frame
            .iter()
            .map(|b| {
                let [x, y, z] = b.center;
                FrameBox {
                    name: b.name.clone(),
                    mounted: b.mounted_cluster,
                    pose: Pose::translation(x, y, z),
                    cuboid: Cuboid::new(Vector::from(b.half_extents)),
                }
            })
            .collect();
        Self {
            links,
            radius: c.link_radius_m,
            min_link: c.min_link_distance_m,
            min_frame: c.min_frame_clearance_m,
            frame,
            offsets: std::array::from_fn(|i| Vector3::from(kinematics.clusters()[i].offset)),
        }
    }

    /// The capsule of `link` with the tool at `p` and the carts at `q`, in world coordinates.
    fn capsule(&self, link: &Link, p: &Vector3<f64>, q: &Vector3<f64>) -> Capsule {
        let i = link.cluster - 1;
        let cart_end = self.offsets[i] + Vector3::x() * q[i] + link.offset;
        Capsule::new(v(cart_end), v(p + link.offset), self.radius)
    }

    /// Checks every sample of a motion given as tool points and cart positions (m). Returns the
    /// closest approaches, or `(sample, reason)` for the first violation.
    pub fn check(&self, tool: &[Vector3<f64>], carts: &[Vector3<f64>]) -> Result<MotionCheck, (usize, String)> {
        let label = |l: &Link| format!("{}.{}", l.cluster, l.index);
        let id = Pose::identity();
        let mut out = MotionCheck {
            min_link_distance_m: f64::INFINITY,
            min_link_pair: (0, String::new(), String::new()),
            min_frame_clearance_m: f64::INFINITY,
            min_frame_pair: (0, String::new(), String::new()),
        };
        let nl = self.links.len();
        let mut caps: Vec<Capsule> = Vec::with_capacity(nl);
        let mut prev: Vec<Capsule> = Vec::with_capacity(nl);
        let mut moved = vec![0.0; nl];
        // Per pair: the last exact distance minus how far the capsules have moved since — a
        // lower bound of the current distance (a capsule cannot get closer to anything than its
        // endpoints move). The exact query runs only when that bound is not enough.
        let mut link_bound = vec![f64::NEG_INFINITY; nl * nl];
        let mut frame_bound = vec![f64::NEG_INFINITY; nl * self.frame.len()];
        for (s, (p, q)) in tool.iter().zip(carts).enumerate() {
            std::mem::swap(&mut caps, &mut prev);
            caps.clear();
            caps.extend(self.links.iter().map(|l| self.capsule(l, p, q)));
            for (k, c) in caps.iter().enumerate() {
                moved[k] = prev.get(k).map_or(f64::INFINITY, |o| {
                    (c.segment.a - o.segment.a)
                        .length()
                        .max((c.segment.b - o.segment.b).length())
                });
            }
            for (a, la) in self.links.iter().enumerate() {
                for (b, lb) in self.links.iter().enumerate().skip(a + 1) {
                    // Links of one cluster are parallel at fixed offsets: their distance never changes.
                    if la.cluster == lb.cluster {
                        continue;
                    }
                    let bound = &mut link_bound[a * nl + b];
                    *bound -= moved[a] + moved[b];
                    if *bound >= self.min_link && *bound >= out.min_link_distance_m {
                        continue;
                    }
                    // Capsule–capsule distance is segment–segment distance minus both radii.
                    let (s1, s2) = (&caps[a].segment, &caps[b].segment);
                    let (l1, l2) = closest_points_segment_segment_with_locations(&id, s1, s2);
                    let d = ((s1.point_at(&l1) - s2.point_at(&l2)).length() - 2.0 * self.radius).max(0.0);
                    *bound = d;
                    if d < out.min_link_distance_m {
                        out.min_link_distance_m = d;
                        out.min_link_pair = (s, label(la), label(lb));
                    }
                    if d < self.min_link {
                        return Err((
                            s,
                            format!(
                                "links {} and {} are {:.2} mm apart (minimum {:.2} mm)",
                                label(la),
                                label(lb),
                                d * 1e3,
                                self.min_link * 1e3
                            ),
                        ));
                    }
                }
                for (f, fb) in self.frame.iter().enumerate() {
                    if fb.mounted == la.cluster {
                        continue;
                    }
                    let bound = &mut frame_bound[a * self.frame.len() + f];
                    *bound -= moved[a];
                    if *bound >= self.min_frame && *bound >= out.min_frame_clearance_m {
                        continue;
                    }
                    let d = query::distance(&id, &caps[a], &fb.pose, &fb.cuboid).map_or(0.0, |d| d.distance);
                    *bound = d;
                    if d < out.min_frame_clearance_m {
                        out.min_frame_clearance_m = d;
                        out.min_frame_pair = (s, label(la), fb.name.clone());
                    }
                    if d < self.min_frame {
                        return Err((
                            s,
                            format!(
                                "link {} is {:.2} mm from {} (minimum {:.2} mm)",
                                label(la),
                                d * 1e3,
                                fb.name,
                                self.min_frame * 1e3
                            ),
                        ));
                    }
                }
            }
        }
        Ok(out)
    }
}
