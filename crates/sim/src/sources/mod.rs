//! The built-in task sources, registered under these names (see [`crate::registry`]):
//!
//! | name | source | level of the default stack |
//! |---|---|---|
//! | `obstacles` | [`ObstacleSource`]: a barrier per obstacle, and per polygon or polyline edge, within reach | safety |
//! | `separation` | [`SeparationSource`]: a barrier per neighbour within reach | safety |
//! | `mission` | [`MissionSource`]: each vehicle's goal, `target` or `formation` | mission |
//! | `target` | [`TargetSource`]: go to the goal point (or stop) | (part of `mission`) |
//! | `formation` | [`FormationSource`]: the formation velocity uᵢ + v(t) | (part of `mission`) |
//! | `comm-range` | [`CommRangeSource`]: keep within range of the leader | (not in the default) |
//! | `tether` | [`TetherSource`]: the towfish within its cable's reach of the depressor | safety, with a `[tow]` |

mod barriers;
pub(crate) mod lists;
mod mission;
mod range;
mod shapes;
mod tether;

pub use barriers::{BAND_SPEED_FACTOR, OBSTACLE_SKIN_FACTOR, ObstacleSource, SeparationSource};
pub use lists::{LIST_HEADROOM_ITEMS, LIST_HEADROOM_PER_VEHICLE, LIST_RADIUS_SLACK};
pub use mission::{FormationSource, MissionSource, TargetSource};
pub use range::{CommRangeSource, DEFAULT_COMM_RANGE};
pub use shapes::MAX_SHAPE_LIST_ROOM;
pub use tether::TetherSource;
