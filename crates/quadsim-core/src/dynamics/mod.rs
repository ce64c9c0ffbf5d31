//! Rigid-body quadcopter dynamics of the seed model: pure, infallible, no I/O, no clock.
//!
//! State `x = [p, q, v, ω]` (world position, body→world unit quaternion `w,x,y,z`, world velocity,
//! body rates) plus the four actual motor thrusts when a motor lag is configured.
//!
//! ```text
//! ṗ = v
//! q̇ = ½ q ⊗ (0, ω)
//! v̇ = −g ẑ + rotate(q, [0, 0, ΣF/m]) + rotate(q, −D ⊙ rotate(q⁻¹, v)) / m
//! ω̇ = I⁻¹ (τ − ω × Iω),   τ = [ℓ(F2 − F4), ℓ(F3 − F1), (F1 − F2 + F3 − F4)/k]
//! Ḟᵢ = (Fᵢ,cmd − Fᵢ)/τ_m            (only when motors.time_constant > 0)
//! ```
//! `D` is the optional body-frame linear drag; with `D = 0` and no motor lag this is exactly the
//! seed's model.

mod airframe;
mod integrator;
mod model;
mod state;

pub use airframe::Airframe;
pub use integrator::Integrator;
pub use model::{rotate, rotate_inverse, Model};
pub use state::{Derivative, OdeState, RigidBody, Vehicle, VehicleDerivative};
