//! Containers: the die with its punches, the periodic box, open space; and the control law of
//! the pressure-controlled top punch.

use crate::forces::{DieGeometry, WallSprings, WallTally};
use crate::math::Vec3;
use crate::neighbour::PeriodicSpace;
use bevy_ecs::prelude::*;

/// What holds the particles (a resource).
#[derive(Resource, Debug, Clone, serde::Serialize, serde::Deserialize)]
pub enum Walls {
    /// Rigid frictionless cylindrical die along z, bottom punch at z = 0, top punch moving.
    Die(DieState),
    /// Periodic box, minimum-image contacts, no walls.
    Periodic(PeriodicSpace),
    /// No walls.
    Open,
    /// Open space above a rigid plate at z = 0 (the bottom punch's contact law and
    /// `wall_friction`).
    Floor(FloorState),
}

/// The floor of an open container.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct FloorState {
    /// Tangential springs of the floor contacts.
    pub springs: WallSprings,
    /// Floor sums of the last force pass (the floor's force is `bottom_force`).
    pub last: WallTally,
}

impl Walls {
    /// Whether the container is a die.
    pub fn is_die(&self) -> bool {
        matches!(self, Walls::Die(_))
    }
    /// Specimen volume, m³ (die: π D²/4 · H; box: its volume; open: `None`).
    pub fn volume(&self) -> Option<f64> {
        match self {
            Walls::Die(d) => Some(d.area() * d.geometry.top),
            Walls::Periodic(p) => Some(p.size.x * p.size.y * p.size.z),
            Walls::Open | Walls::Floor(_) => None,
        }
    }
}

/// The die and its top punch.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct DieState {
    /// Radius, top punch height and velocity.
    pub geometry: DieGeometry,
    /// The top punch's controller.
    pub servo: PunchServo,
    /// Wall sums of the last force pass.
    pub last: WallTally,
    /// Tangential springs of the wall contacts (empty without wall friction).
    pub springs: WallSprings,
}

impl DieState {
    /// Die cross-section π D²/4, m².
    pub fn area(&self) -> f64 {
        std::f64::consts::PI * self.geometry.radius * self.geometry.radius
    }
}

/// Controller of the pressure-controlled top punch.
///
/// The punch is moved kinematically by a proportional–integral servo on the force error
/// `e = F_c − F_a` (measured contact force on the punch minus the applied force `p·A`), with a
/// feed-forward of the pressure ramp:
///
/// `v = −(dF_a/dt)/K + G (e + (1/T_i) ∫ e dt)`, `G = 1/(τ K)`, `T_i = 2τ`,
///
/// where `K = M A / H` estimates the axial stiffness of the specimen from the constrained
/// modulus of a random packing of linear springs, `M = 3 Z φ k_n / (10 π r̄)` (with the current
/// coordination `Z` and density `φ`), and `τ` is the period `4H/c` of the specimen's lowest
/// axial mode for a dense packing (`Z = 6`, `φ = 0.6`, `c = √(M/(φ ρ S))`) divided by 2π (the
/// inverse of its angular frequency). The servo is
/// therefore no faster than the specimen's own dynamics (so the punch settles instead of ringing at
/// a hold) and the PI pair (`T_i = 2τ`, damping ratio ≈ 0.7) tracks ramps and creep without
/// steady lag. Its state carries over from one phase to the next.
/// The velocity is capped at `0.05 H/τ`; the integral is frozen while the cap is active. The
/// gain is also capped at `0.5/(n k_n Δt)`, `n` the particles touching the punch, so the servo
/// is stable on its own whatever `K` (one or two particles in a die make `K` meaningless).
///
/// When a new phase changes the mass scaling or the time step, `G` and `τ` change at once (τ ∝
/// √S), and with them the integral's term `G ∫ e dt / T_i`, the velocity that holds a steady
/// creep. Where that term would grow (a lighter phase), the integral is rescaled so that it goes
/// on unchanged (bumpless transfer): otherwise a phase whose S is 10⁴× below the last one would
/// drive the punch with 10⁴× the last phase's creep rate. Where it would shrink (a heavier
/// phase), it shrinks: the last phase's rate, often a pressure ramp's, is not carried into a
/// hold.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct PunchServo {
    /// ∫ e dt, N s.
    pub integral: f64,
    /// The integral's coefficient `G / T_i` (1/(N s) · m/s) at the last update, with the mass
    /// scaling and time step it was computed at; 0 before the first update.
    #[serde(default)]
    pub coefficient: f64,
    /// Mass scaling of the last update.
    #[serde(default)]
    pub mass_scaling: f64,
    /// Time step of the last update, s.
    #[serde(default)]
    pub dt: f64,
}

/// Inputs of one servo update.
#[derive(Debug, Clone, Copy)]
pub struct ServoInput {
    /// Measured force of the particles on the top punch, N.
    pub contact_force: f64,
    /// Particles touching the top punch.
    pub punch_contacts: usize,
    /// Applied pressure, Pa, and its rate, Pa/s.
    pub pressure: f64,
    /// Rate of the applied pressure, Pa/s.
    pub pressure_rate: f64,
    /// Current coordination number (particle contacts per particle).
    pub coordination: f64,
    /// Σ V_p, m³.
    pub solid_volume: f64,
    /// Mean radius, m.
    pub mean_radius: f64,
    /// k_n, N/m.
    pub stiffness: f64,
    /// ρ, kg/m³.
    pub density: f64,
    /// Mass scaling S.
    pub mass_scaling: f64,
    /// Time step, s.
    pub dt: f64,
}

impl PunchServo {
    /// Servo time constant τ for a die of cross-section `area` and height `h`, s.
    pub fn time_constant(inp: &ServoInput, h: f64) -> f64 {
        crate::params::axial_period(
            inp.stiffness,
            inp.mean_radius,
            inp.density,
            inp.mass_scaling,
            h,
        )
    }

    /// New punch velocity (m/s, positive up) for this step.
    pub fn velocity(&mut self, inp: &ServoInput, area: f64, h: f64) -> f64 {
        let phi = (inp.solid_volume / (area * h)).clamp(0.05, 0.95);
        let modulus = crate::params::packing_modulus(
            inp.coordination.max(0.5),
            phi,
            inp.stiffness,
            inp.mean_radius,
        );
        let k = modulus * area / h;
        let tau = Self::time_constant(inp, h) / std::f64::consts::TAU;
        // explicit stability of the servo itself: the punch may not move, in one step, more than
        // half the force error over the stiffness of its own contacts (n k_n bounds it above)
        let local = inp.punch_contacts.max(1) as f64 * inp.stiffness;
        let gain = (1.0 / (tau * k)).min(0.5 / (local * inp.dt));
        let error = inp.contact_force - inp.pressure * area;
        let feed_forward = -inp.pressure_rate * area / k;
        let v_max = 0.05 * h / tau;
        let coefficient = gain / (2.0 * tau);
        if self.coefficient > 0.0
            && coefficient > self.coefficient
            && (inp.mass_scaling != self.mass_scaling || inp.dt != self.dt)
        {
            self.integral *= self.coefficient / coefficient;
        }
        (self.coefficient, self.mass_scaling, self.dt) = (coefficient, inp.mass_scaling, inp.dt);
        // the integral alone may not ask for more than the cap: frozen beyond it (below), it
        // would hold the punch at the cap for ever (a transfer from a phase of far faster
        // dynamics could leave it there)
        if coefficient > 0.0 && (coefficient * self.integral).abs() > v_max {
            self.integral = (v_max / coefficient).copysign(self.integral);
        }
        let v = feed_forward + gain * (error + self.integral / (2.0 * tau));
        if v.abs() < v_max {
            self.integral += error * inp.dt;
            v
        } else {
            v.clamp(-v_max, v_max)
        }
    }
}

/// Whether a position lies outside the container by more than `margin` (m).
pub fn outside(walls: &Walls, x: &Vec3, margin: f64) -> bool {
    match walls {
        Walls::Die(d) => {
            let g = &d.geometry;
            (x.x * x.x + x.y * x.y).sqrt() > g.radius + margin
                || x.z < -margin
                || x.z > g.top + margin
        }
        Walls::Floor(_) => x.z < -margin,
        Walls::Periodic(_) | Walls::Open => false,
    }
}

#[cfg(test)]
mod tests {
    use super::{PunchServo, ServoInput};

    /// A hold's inputs at mass scaling `s` with a punch force `error` N above the applied one.
    fn hold(s: f64, error: f64) -> ServoInput {
        let (area, pressure) = (std::f64::consts::PI * 1e-8, 30e6);
        ServoInput {
            contact_force: pressure * area + error,
            punch_contacts: 20,
            pressure,
            pressure_rate: 0.0,
            coordination: 6.0,
            solid_volume: 0.6 * area * 1e-4,
            mean_radius: 8e-6,
            stiffness: 1e5,
            density: 5910.0,
            mass_scaling: s,
            dt: 1e-3 * (s / 1e14).sqrt(),
        }
    }

    #[test]
    fn a_lighter_phase_carries_the_servos_creep_velocity_over_and_a_heavier_one_lowers_it() {
        let (area, h) = (std::f64::consts::PI * 1e-8, 1e-4);
        let mut servo = PunchServo::default();
        // a steady error builds the integral up at S = 1e14
        for _ in 0..200 {
            servo.velocity(&hold(1e14, 1e-4), area, h);
        }
        let creep = |servo: &PunchServo, s: f64| {
            // the integral's term alone: the velocity at no error minus that at no integral
            let mut with = servo.clone();
            let mut without = servo.clone();
            without.integral = 0.0;
            with.velocity(&hold(s, 0.0), area, h) - without.velocity(&hold(s, 0.0), area, h)
        };
        let before = creep(&servo, 1e14);
        assert!(before != 0.0);
        // 10⁴× lighter: G/T_i grows 10⁴×; the term goes on, not 10⁴× faster
        let lighter = creep(&servo, 1e10);
        assert!(
            (lighter / before - 1.0).abs() < 1e-9,
            "{lighter} against {before}"
        );
        // 10⁴× heavier: the term shrinks with G/T_i, as it always did
        let heavier = creep(&servo, 1e18);
        assert!(
            heavier.abs() < 1e-3 * before.abs(),
            "{heavier} against {before}"
        );
    }

    #[test]
    fn the_servos_integral_alone_never_holds_the_punch_beyond_its_velocity_cap() {
        let (area, h) = (std::f64::consts::PI * 1e-8, 1e-4);
        let mut servo = PunchServo {
            integral: 1e30,
            ..Default::default()
        };
        // the first update clamps the integral to what the cap allows; the punch force then
        // falls short (a negative error) and the punch turns back within a few steps
        let mut v = servo.velocity(&hold(1e14, 0.0), area, h);
        let cap = v;
        for _ in 0..50 {
            v = servo.velocity(&hold(1e14, -1e-3), area, h);
        }
        assert!(cap > 0.0 && v < cap, "{v} against the cap {cap}");
    }
}
