//! Poses: joint angles within each joint's limits, and forward kinematics.
//!
//! A pose rotates every bone about its joint (bend about local x and y, twist about local z) and
//! nothing else, so bone lengths and attachment points are kept: the near-isometric articulation
//! SHREC'15 made in a modelling tool (Lian et al. 2015, section 2). Topology-changed poses bring
//! the tip of one part onto another by a seeded random-search descent over the joints of one
//! chain, still within the limits. Hand-written: a forward-kinematics pass is a dozen lines.

use crate::geom::{add, dot, norm, scale, sub, Rot, V3};
use crate::plan::{BodyPlan, Contact, Prim};
use rand::Rng;
use serde::Serialize;

/// Joint angles per bone: `[bend x, bend y, twist]` in radians.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Pose {
    /// One angle triple per bone, in the plan's bone order.
    pub angles: Vec<[f64; 3]>,
}

/// A bone's world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// The joint position (the bone's start).
    pub origin: V3,
    /// World orientation; the bone runs along `rot * z`.
    pub rot: Rot,
}

impl Pose {
    /// The rest pose (all angles zero): the base model.
    pub fn rest(plan: &BodyPlan) -> Pose {
        Pose {
            angles: vec![[0.0; 3]; plan.bones.len()],
        }
    }
}

/// A random pose: each angle uniform within its limits, scaled by the plan's amplitude (and
/// clamped back into the limits).
pub fn pose(plan: &BodyPlan, rng: &mut impl Rng) -> Pose {
    let a = plan.amplitude;
    let angles = plan
        .bones
        .iter()
        .map(|b| {
            let mut t = [0.0; 3];
            for (k, v) in t.iter_mut().enumerate() {
                let [lo, hi] = b.limits[k];
                *v = if hi > lo {
                    (a * rng.random_range(lo..hi)).clamp(lo, hi)
                } else {
                    lo
                };
            }
            t
        })
        .collect();
    Pose { angles }
}

/// World frames of all bones (forward kinematics).
pub fn frames(plan: &BodyPlan, pose: &Pose) -> Vec<Frame> {
    let mut out: Vec<Frame> = Vec::with_capacity(plan.bones.len());
    for (i, b) in plan.bones.iter().enumerate() {
        let [bx, by, tw] = pose.angles[i];
        let joint = Rot::axis_angle([1.0, 0.0, 0.0], bx)
            .mul(&Rot::axis_angle([0.0, 1.0, 0.0], by))
            .mul(&Rot::axis_angle([0.0, 0.0, 1.0], tw));
        let local = b.rest.mul(&joint);
        let f = match b.parent {
            None => Frame {
                origin: b.anchor,
                rot: local,
            },
            Some(p) => {
                let pf = out[p];
                Frame {
                    origin: add(pf.origin, pf.rot.apply(b.anchor)),
                    rot: pf.rot.mul(&local),
                }
            }
        };
        out.push(f);
    }
    out
}

/// Start (joint) and tip positions of every bone.
pub fn joint_positions(plan: &BodyPlan, pose: &Pose) -> Vec<(V3, V3)> {
    frames(plan, pose)
        .iter()
        .zip(&plan.bones)
        .map(|(f, b)| (f.origin, add(f.origin, f.rot.apply([0.0, 0.0, b.length]))))
        .collect()
}

/// All primitives of the posed model in world coordinates.
pub fn world_prims(plan: &BodyPlan, pose: &Pose) -> Vec<Prim> {
    let fr = frames(plan, pose);
    let mut out = Vec::new();
    for (b, f) in plan.bones.iter().zip(&fr) {
        let to_world = |p: V3| add(f.origin, f.rot.apply(p));
        if b.r0 > 0.0 {
            out.push(Prim::Cone {
                a: f.origin,
                b: to_world([0.0, 0.0, b.length]),
                ra: b.r0,
                rb: b.r1,
            });
        }
        for p in &b.extras {
            out.push(match *p {
                Prim::Cone { a, b, ra, rb } => Prim::Cone {
                    a: to_world(a),
                    b: to_world(b),
                    ra,
                    rb,
                },
                Prim::Torus {
                    center,
                    axis,
                    major,
                    minor,
                } => Prim::Torus {
                    center: to_world(center),
                    axis: f.rot.apply(axis),
                    major,
                    minor,
                },
            });
        }
    }
    out
}

/// Distance from `p` to the segment `a`-`b` and the segment parameter of the closest point.
pub(crate) fn segment_distance(p: V3, a: V3, b: V3) -> (f64, f64) {
    let ab = sub(b, a);
    let l2 = dot(ab, ab);
    let t = if l2 > 0.0 {
        (dot(sub(p, a), ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (norm(sub(p, add(a, scale(ab, t)))), t)
}

/// The signed gap between the tip of `c.tip` and the surface of `c.target` (negative: they overlap).
fn contact_gap(plan: &BodyPlan, pose: &Pose, c: &Contact) -> f64 {
    let jp = joint_positions(plan, pose);
    let tip = jp[c.tip].1;
    let (a, b) = jp[c.target];
    let (d, t) = segment_distance(tip, a, b);
    let bt = &plan.bones[c.target];
    d - plan.bones[c.tip].r1 - (bt.r0 + t * (bt.r1 - bt.r0))
}

/// The joints (bone indices) that a contact may move: `tip` and its ancestors, `chain` of them.
fn chain_joints(plan: &BodyPlan, c: &Contact) -> Vec<usize> {
    let mut out = Vec::new();
    let mut cur = Some(c.tip);
    while let Some(i) = cur {
        if out.len() == c.chain {
            break;
        }
        out.push(i);
        cur = plan.bones[i].parent;
    }
    out
}

/// How far beyond its normal range a contact chain's joint may go (a factor on the range about
/// its centre): SHREC'15's topology-changed poses pushed parts together further than the usual
/// articulation.
pub const CONTACT_RANGE: f64 = 1.5;

/// A topology-changed pose: starts from a random pose and moves the contact's chain (within
/// [`CONTACT_RANGE`] times the joint ranges) by random-search descent, with restarts, until the
/// tip overlaps the target by about half the tip radius. Returns the pose and the final gap
/// (negative when the parts overlap).
pub fn contact_pose(plan: &BodyPlan, contact: &Contact, rng: &mut impl Rng) -> (Pose, f64) {
    let joints = chain_joints(plan, contact);
    let want = -0.5 * plan.bones[contact.tip].r1.max(0.02);
    let cost = |q: &Pose| (contact_gap(plan, q, contact) - want).abs();
    let range = |j: usize, k: usize| {
        let [lo, hi] = plan.bones[j].limits[k];
        let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo) * CONTACT_RANGE);
        [mid - half, mid + half]
    };
    let mut best_pose = pose(plan, rng);
    let mut best = cost(&best_pose);
    for _restart in 0..4 {
        let mut p = pose(plan, rng);
        let mut c0 = cost(&p);
        let iters = 400;
        for it in 0..iters {
            let step = 0.8 * (1.0 - it as f64 / iters as f64) + 0.01;
            let mut q = p.clone();
            for &j in &joints {
                for k in 0..3 {
                    let [lo, hi] = range(j, k);
                    if hi > lo {
                        let v = q.angles[j][k] + step * rng.random_range(-1.0..1.0);
                        q.angles[j][k] = v.clamp(lo, hi);
                    }
                }
            }
            let c = cost(&q);
            if c < c0 {
                c0 = c;
                p = q;
            }
        }
        if c0 < best {
            best = c0;
            best_pose = p;
        }
        if contact_gap(plan, &best_pose, contact) < 0.0 {
            break;
        }
    }
    let gap = contact_gap(plan, &best_pose, contact);
    (best_pose, gap)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalogue;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn bone_lengths_and_attachments_are_kept_in_every_pose() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for c in 0..catalogue::NUM_CLASSES {
            let plan = catalogue::class(c);
            for _ in 0..5 {
                let p = pose(&plan, &mut rng);
                let fr = frames(&plan, &p);
                let jp = joint_positions(&plan, &p);
                for (i, b) in plan.bones.iter().enumerate() {
                    let len = norm(sub(jp[i].1, jp[i].0));
                    assert!((len - b.length).abs() < 1e-9, "{} bone {i}", plan.name);
                    if let Some(par) = b.parent {
                        // The joint stays at the same place in the parent's frame.
                        let f = fr[par];
                        let want = add(f.origin, f.rot.apply(b.anchor));
                        assert!(norm(sub(want, jp[i].0)) < 1e-9);
                    }
                }
            }
        }
    }

    #[test]
    fn pose_angles_stay_within_limits() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for c in 0..catalogue::NUM_CLASSES {
            let plan = catalogue::class(c);
            let p = pose(&plan, &mut rng);
            for (b, a) in plan.bones.iter().zip(&p.angles) {
                for (v, [lo, hi]) in a.iter().zip(b.limits) {
                    assert!(*v >= lo && *v <= hi);
                }
            }
        }
    }

    #[test]
    fn contact_pose_brings_the_parts_together() {
        let plan = catalogue::class(0);
        let c = plan.contacts[0];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let rest_gap = contact_gap(&plan, &Pose::rest(&plan), &c);
        let (_, gap) = contact_pose(&plan, &c, &mut rng);
        assert!(rest_gap > 0.0);
        assert!(gap < 0.0, "gap {gap}");
    }
}
