//! The rapier2d world that the hand, the rope and the robot simulators
//! share: a plane seen from above (no gravity), with its sets of bodies,
//! colliders and joints, the pipeline and its caches, and one call that
//! steps it.
//!
//! Each simulator builds its own bodies, colliders and joints, hands them
//! to [`World::new`] with its integration parameters, and then reads and
//! changes them through the public sets between calls to [`World::step`].
//! A [`World`] adds nothing to rapier's own step: the same sets and
//! parameters step to the same numbers, bit for bit.

use rapier2d::prelude::*;

/// Rapier's default integration parameters with a time step of `dt`
/// seconds: what each simulator starts from.
pub fn integration(dt: f32) -> IntegrationParameters {
    IntegrationParameters {
        dt,
        ..IntegrationParameters::default()
    }
}

/// A planar rapier2d world: the sets a simulator builds and reads, and
/// the pipeline that steps them.
///
/// Cloning copies every set and cache that carries state from one step to
/// the next, and starts a fresh pipeline (it holds only scratch buffers).
pub struct World {
    /// The rigid bodies.
    pub bodies: RigidBodySet,
    /// The colliders, with or without a parent body.
    pub colliders: ColliderSet,
    /// The impulse joints.
    pub joints: ImpulseJointSet,
    /// The multibody joints (none of the simulators uses them).
    pub multibody: MultibodyJointSet,
    /// The soft bodies (none of the simulators uses them).
    pub soft: SoftBodySet,
    /// The broad phase.
    pub broad: BroadPhaseBvh,
    /// The narrow phase: the contact pairs of the last step.
    pub narrow: NarrowPhase,
    /// The islands of bodies that sleep and wake together.
    pub islands: IslandManager,
    /// The continuous collision detection solver.
    pub ccd: CCDSolver,
    /// The integration parameters of every step.
    pub integration: IntegrationParameters,
    pipeline: PhysicsPipeline,
}

impl World {
    /// A world of these bodies, colliders and joints, stepped with
    /// `integration`; no multibody joints, no soft bodies, nothing in
    /// contact yet.
    pub fn new(
        bodies: RigidBodySet,
        colliders: ColliderSet,
        joints: ImpulseJointSet,
        integration: IntegrationParameters,
    ) -> Self {
        Self {
            bodies,
            colliders,
            joints,
            multibody: MultibodyJointSet::new(),
            soft: SoftBodySet::new(),
            broad: BroadPhaseBvh::new(),
            narrow: NarrowPhase::new(),
            islands: IslandManager::new(),
            ccd: CCDSolver::new(),
            integration,
            pipeline: PhysicsPipeline::new(),
        }
    }

    /// The time step (s).
    pub fn dt(&self) -> f32 {
        self.integration.dt
    }

    /// Advances the world by one time step, without gravity, hooks or
    /// events.
    pub fn step(&mut self) {
        self.pipeline.step(
            Vector::ZERO,
            &self.integration,
            &mut self.islands,
            &mut self.broad,
            &mut self.narrow,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.joints,
            &mut self.multibody,
            &mut self.soft,
            &mut self.ccd,
            &(),
            &(),
        );
    }
}

impl Clone for World {
    fn clone(&self) -> Self {
        Self {
            bodies: self.bodies.clone(),
            colliders: self.colliders.clone(),
            joints: self.joints.clone(),
            multibody: self.multibody.clone(),
            soft: self.soft.clone(),
            broad: self.broad.clone(),
            narrow: self.narrow.clone(),
            islands: self.islands.clone(),
            ccd: self.ccd.clone(),
            integration: self.integration,
            pipeline: PhysicsPipeline::new(),
        }
    }
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("bodies", &self.bodies.len())
            .field("colliders", &self.colliders.len())
            .field("joints", &self.joints.len())
            .field("dt", &self.integration.dt)
            .finish_non_exhaustive()
    }
}
