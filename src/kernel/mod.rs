//! The extremal integrator (PROBLEM.md §2–§7), written once: the right-hand side and the
//! plain RK4 step are generic over a number of lanes `L` (one lane is the scalar kernel, the
//! polish's and the traces'; sixteen are the CPU batch kernel's block), and the event step's
//! stages are written for one candidate and taken by both. The WGSL kernels mirror it file
//! for file, with the same function names and the same loop shape:
//!
//! | Rust | WGSL | what |
//! |---|---|---|
//! | `constants.rs` (crate root) | `shared/constants.wgsl` (generated) | tolerances, budgets, status codes, limits |
//! | [`state`] | `shared/types.wgsl` (`St`) | the state's slots |
//! | `terrain::bspline` | `shared/terrain.wgsl` | the terrain interpolant |
//! | [`dynamics`] | `shared/dynamics.wgsl` | the right-hand side (`rhs` / `eval`) |
//! | [`step`] | `shared/step.wgsl` | `rk4`, `has_event`, `accept` |
//! | [`events`] | `shared/events.wgsl` | `hermite`, `bracket_root` |
//! | [`locate`] | `shared/locate.wgsl` | `locate_exit`, `locate_arrival` |
//! | [`refine`] | `shared/refine.wgsl` | `refine_arrival` |
//! | [`separation`] | `shared/separation.wgsl` | `separation` |
//! | [`apply`] | `shared/apply.wgsl` | `apply_collision`, `apply_arrival`, `apply_step`, `finish` |
//! | [`prune`] | `shared/prune.wgsl` | `hopeless` |
//! | [`integrate`] | `integrate.wgsl` | plain steps, then `event_step` |
//! | [`outcome`] | `shared/types.wgsl` (`CandResult`) | what a candidate ends with |
//!
//! [`lanes`] drives blocks of candidates on the CPU; the GPU runs one candidate per invocation
//! in resumable passes (`backend::gpu`).

pub mod apply;
pub mod dynamics;
pub mod events;
pub mod flight;
pub mod integrate;
pub mod lanes;
pub mod locate;
pub mod outcome;
pub mod prune;
pub mod refine;
pub mod separation;
pub mod state;
pub mod step;
pub mod trace;

pub use dynamics::{Dynamics, Eval, Fault, Shape};
pub use flight::{Flight, Landed, Launch};
pub use integrate::integrate;
pub use outcome::{Outcome, Status};
pub use state::{initial_state, State, C1, C2, NS};
pub use trace::{Recorder, Trace, TracePoint};
