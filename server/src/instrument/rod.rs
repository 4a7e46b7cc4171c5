//! A rod: nodes along an instrument, each a position and an orientation
//! (`d3` along the rod), with their velocities, lumped masses and rotary
//! inertias, and its elements' rest state. The proximal end is node 0.

use nalgebra::{UnitQuaternion, Vector6};

use super::cosserat::{curvature_of_bend, ElementRest, ElementStrain};
use super::section::{RodMaterial, Section};
use super::shape::PreShape;
use crate::{Real, Vec3};

/// A softer distal segment: its length (m), material and Coulomb
/// friction coefficient against the wall (a coated tip slides easier).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DistalSegment {
    pub length: Real,
    pub material: RodMaterial,
    pub friction: Real,
}

/// An instrument as its datasheet gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InstrumentSpec {
    /// Total length (m).
    pub length: Real,
    pub section: Section,
    pub body: RodMaterial,
    pub tip: Option<DistalSegment>,
    pub shape: PreShape,
    /// The body's Coulomb friction coefficient against the wall.
    pub friction: Real,
}

impl InstrumentSpec {
    /// The material and friction coefficient at arc length `s` from the
    /// proximal end.
    pub fn segment_at(&self, s: Real) -> (RodMaterial, Real) {
        match self.tip {
            Some(t) if s >= self.length - t.length => (t.material, t.friction),
            _ => (self.body, self.friction),
        }
    }
}

/// The rod's nodes and elements.
#[derive(Debug, Clone)]
pub struct Rod {
    pub(crate) position: Vec<Vec3>,
    pub(crate) orientation: Vec<UnitQuaternion<Real>>,
    pub(crate) velocity: Vec<Vec3>,
    /// Spatial angular velocity (rad/s).
    pub(crate) spin: Vec<Vec3>,
    pub(crate) mass: Vec<Real>,
    /// Rotary inertia about `(d1, d2, d3)` (kg·m²).
    pub(crate) inertia: Vec<Vec3>,
    pub(crate) clamped: Vec<bool>,
    /// The section's outer radius (m) and friction coefficient at a node.
    pub(crate) radius: Vec<Real>,
    pub(crate) friction: Vec<Real>,
    /// Each node's arc length from the instrument's proximal end (m).
    pub(crate) arc: Vec<Real>,
    pub(crate) rest: Vec<ElementRest>,
}

/// An element of the instrument between arc lengths `s0` and `s1`: its
/// section at the middle, its pre-shape over the span.
fn element_rest(spec: &InstrumentSpec, s0: Real, s1: Real) -> ElementRest {
    let l0 = s1 - s0;
    ElementRest {
        length: l0,
        curvature: curvature_of_bend(Vec3::x(), spec.shape.turn_between(s0, s1, spec.length), l0),
        section: spec.section.stiffness(&spec.segment_at(0.5 * (s0 + s1)).0),
    }
}

impl Rod {
    /// The instrument laid straight from `base` along `direction`, in
    /// elements of at most `element_length`, at rest (a pre-shaped tip
    /// starts straight and springs into its shape).
    pub fn straight(
        spec: &InstrumentSpec,
        base: Vec3,
        direction: Vec3,
        element_length: Real,
    ) -> Rod {
        let elements = (spec.length / element_length).ceil().max(1.0) as usize;
        let l0 = spec.length / elements as Real;
        Rod::straight_part(spec, 0.0, base, direction, l0, elements)
    }

    /// The part of an instrument from arc length `from` (m from its
    /// proximal end) to its distal tip, laid straight from `base` along
    /// `direction` in `elements` elements, the first (proximal) one taking
    /// what the others' `length` leaves.
    pub fn straight_part(
        spec: &InstrumentSpec,
        from: Real,
        base: Vec3,
        direction: Vec3,
        length: Real,
        elements: usize,
    ) -> Rod {
        let d3 = direction.normalize();
        let frame = UnitQuaternion::rotation_between(&Vec3::z(), &d3).unwrap_or_else(|| {
            UnitQuaternion::from_axis_angle(&Vec3::x_axis(), std::f64::consts::PI)
        });
        let n = elements + 1;
        let mut arc: Vec<Real> = (0..n)
            .map(|i| spec.length - length * (n - 1 - i) as Real)
            .collect();
        arc[0] = from;
        let mut rod = Rod {
            position: arc.iter().map(|s| base + d3 * (s - from)).collect(),
            orientation: vec![frame; n],
            velocity: vec![Vec3::zeros(); n],
            spin: vec![Vec3::zeros(); n],
            mass: vec![0.0; n],
            inertia: vec![Vec3::zeros(); n],
            clamped: vec![false; n],
            radius: vec![0.5 * spec.section.outer_diameter; n],
            friction: arc.iter().map(|s| spec.segment_at(*s).1).collect(),
            arc,
            rest: Vec::with_capacity(elements),
        };
        for e in 0..elements {
            rod.rest
                .push(element_rest(spec, rod.arc[e], rod.arc[e + 1]));
        }
        rod.lump_masses();
        rod
    }

    /// Room for `nodes` nodes, so a deployment that adds them does not
    /// allocate in a step.
    pub(crate) fn reserve(&mut self, nodes: usize) {
        let more = nodes.saturating_sub(self.nodes());
        for v in [
            &mut self.position,
            &mut self.velocity,
            &mut self.spin,
            &mut self.inertia,
        ] {
            v.reserve(more);
        }
        self.orientation.reserve(more);
        for v in [
            &mut self.mass,
            &mut self.radius,
            &mut self.friction,
            &mut self.arc,
        ] {
            v.reserve(more);
        }
        self.clamped.reserve(more);
        self.rest.reserve(more);
    }

    /// Each node's mass and rotary inertia: half of each element's beside
    /// it.
    fn lump_masses(&mut self) {
        for i in 0..self.nodes() {
            self.mass[i] = 0.0;
            self.inertia[i] = Vec3::zeros();
        }
        for (e, r) in self.rest.iter().enumerate() {
            for node in [e, e + 1] {
                self.mass[node] += 0.5 * r.length * r.section.linear_density;
                self.inertia[node] += r.section.rotary_inertia * (0.5 * r.length);
            }
        }
    }

    /// Node 0's arc length (m from the instrument's proximal end): where
    /// the simulated part begins.
    pub fn base_arc(&self) -> Real {
        self.arc[0]
    }

    /// The node's arc length from the instrument's proximal end (m).
    pub fn arc(&self, node: usize) -> Real {
        self.arc[node]
    }

    /// Moves where the simulated part begins to arc length `from`, node 0
    /// staying where it is: the first element's rest length becomes
    /// `arc₁ − from` (insertion lengthens it, and its push moves the rest).
    pub(crate) fn set_base_arc(&mut self, spec: &InstrumentSpec, from: Real) {
        self.arc[0] = from;
        self.rest[0] = element_rest(spec, from, self.arc[1]);
        self.friction[0] = spec.segment_at(from).1;
        self.lump_masses();
    }

    /// Splits the first element: a node `length` short of node 1, on the
    /// chord from node 0 and turned part way between their frames, with
    /// their velocities interpolated, so the shape and motion are what
    /// they were.
    pub(crate) fn split_base(&mut self, spec: &InstrumentSpec, length: Real) {
        let span = self.arc[1] - self.arc[0];
        let t = (span - length) / span;
        let lerp = |a: &Vec3, b: &Vec3| a + (b - a) * t;
        let x = lerp(&self.position[0], &self.position[1]);
        let q = self.orientation[0].slerp(&self.orientation[1], t);
        let v = lerp(&self.velocity[0], &self.velocity[1]);
        let w = lerp(&self.spin[0], &self.spin[1]);
        let s = self.arc[1] - length;
        self.position.insert(1, x);
        self.orientation.insert(1, q);
        self.velocity.insert(1, v);
        self.spin.insert(1, w);
        self.mass.insert(1, 0.0);
        self.inertia.insert(1, Vec3::zeros());
        self.clamped.insert(1, false);
        self.radius.insert(1, 0.5 * spec.section.outer_diameter);
        self.friction.insert(1, spec.segment_at(s).1);
        self.arc.insert(1, s);
        self.rest[0] = element_rest(spec, s, self.arc[2]);
        self.rest.insert(0, element_rest(spec, self.arc[0], s));
        self.lump_masses();
    }

    /// Joins the first two elements, dropping node 1 (a rod keeps one
    /// element at least).
    pub(crate) fn merge_base(&mut self, spec: &InstrumentSpec) {
        if self.rest.len() < 2 {
            return;
        }
        for v in [
            &mut self.position,
            &mut self.velocity,
            &mut self.spin,
            &mut self.inertia,
        ] {
            v.remove(1);
        }
        self.orientation.remove(1);
        for v in [
            &mut self.mass,
            &mut self.radius,
            &mut self.friction,
            &mut self.arc,
        ] {
            v.remove(1);
        }
        self.clamped.remove(1);
        self.rest.remove(0);
        self.rest[0] = element_rest(spec, self.arc[0], self.arc[1]);
        self.lump_masses();
    }

    /// Lays the rod along a path, node `i` at the path's arc length
    /// `from + i·l₀`, its frames carried along by parallel transport (no
    /// twist); `path(s)` gives the point and the unit tangent. The rod
    /// keeps its rest shape, so a straight wire laid in a bend is bent.
    pub fn lay_along(&mut self, path: impl Fn(Real) -> (Vec3, Vec3), from: Real) {
        let mut s = from;
        let (_, mut last) = path(s);
        let mut frame = UnitQuaternion::rotation_between(&Vec3::z(), &last).unwrap_or_else(|| {
            UnitQuaternion::from_axis_angle(&Vec3::x_axis(), std::f64::consts::PI)
        });
        for i in 0..self.nodes() {
            let (x, t) = path(s);
            frame = UnitQuaternion::rotation_between(&last, &t).unwrap_or_default() * frame;
            last = t;
            self.position[i] = x;
            self.orientation[i] = frame;
            if i < self.rest.len() {
                s += self.rest[i].length;
            }
        }
    }

    pub fn nodes(&self) -> usize {
        self.position.len()
    }

    pub fn positions(&self) -> &[Vec3] {
        &self.position
    }

    pub fn orientations(&self) -> &[UnitQuaternion<Real>] {
        &self.orientation
    }

    pub fn velocities(&self) -> &[Vec3] {
        &self.velocity
    }

    /// The outer radius (m) and wall friction coefficient at a node.
    pub fn radius(&self, node: usize) -> Real {
        self.radius[node]
    }

    pub fn friction(&self, node: usize) -> Real {
        self.friction[node]
    }

    pub fn rest(&self) -> &[ElementRest] {
        &self.rest
    }

    /// The material tangent `d3` at a node.
    pub fn tangent(&self, node: usize) -> Vec3 {
        self.orientation[node] * Vec3::z()
    }

    /// Holds a node's position and orientation where they are (a clamp, or
    /// a node the caller drives with [`Rod::drive`]).
    pub fn clamp(&mut self, node: usize) {
        self.clamped[node] = true;
    }

    pub fn is_clamped(&self, node: usize) -> bool {
        self.clamped[node]
    }

    /// Moves a node to a pose (a clamped node the caller drives, or a
    /// test's initial condition); its velocities are left as they were.
    pub fn drive(&mut self, node: usize, position: Vec3, orientation: UnitQuaternion<Real>) {
        self.position[node] = position;
        self.orientation[node] = orientation;
    }

    pub fn strain(&self, element: usize) -> ElementStrain {
        let (a, b) = (element, element + 1);
        ElementStrain::at(
            &self.position[a],
            &self.orientation[a],
            &self.position[b],
            &self.orientation[b],
            self.rest[element].length,
        )
    }

    /// The elastic energy (J).
    pub fn energy(&self) -> Real {
        (0..self.rest.len())
            .map(|e| {
                ElementStrain::energy_at(
                    &self.position[e],
                    &self.orientation[e],
                    &self.position[e + 1],
                    &self.orientation[e + 1],
                    &self.rest[e],
                )
            })
            .sum()
    }

    /// The kinetic energy (J), rotary part included.
    pub fn kinetic_energy(&self) -> Real {
        (0..self.nodes())
            .map(|i| {
                let w = self.orientation[i].inverse() * self.spin[i];
                0.5 * self.mass[i] * self.velocity[i].norm_squared()
                    + 0.5 * w.component_mul(&w).dot(&self.inertia[i])
            })
            .sum()
    }

    /// The elastic force and torque `[f; τ]` the rod's first element puts
    /// on node 0.
    pub fn entry_load(&self) -> Vector6<Real> {
        let g = self.strain(0).gradient(&self.rest[0]);
        -g.fixed_rows::<6>(0).into_owned()
    }

    /// Elastic forces and torques on every node, `[f; τ]`, written into
    /// `out` (one per node).
    pub fn elastic_forces(&self, out: &mut [Vector6<Real>]) {
        for o in out.iter_mut() {
            *o = Vector6::zeros();
        }
        for e in 0..self.rest.len() {
            let g = self.strain(e).gradient(&self.rest[e]);
            out[e] -= g.fixed_rows::<6>(0);
            out[e + 1] -= g.fixed_rows::<6>(6);
        }
    }
}
