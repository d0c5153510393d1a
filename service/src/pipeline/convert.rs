//! Bus payloads (already validated) → the core's inputs, in the core's frame-tagged types.
//! The σ travel as the sample gives them; the config's `[noise]` overrides reach the core in
//! its `FilterTuning` ([`crate::pipeline::settings::filter_tuning`]).
//!
//! ```
//! use bus_schema::AidingSample;
//! use ssgc_service::core::inputs::HeadingAid;
//! use ssgc_service::pipeline::convert::aiding_input;
//!
//! let sample = AidingSample {
//!     ref_heading_rad: 0.5,
//!     ref_heading_sigma_rad: 1e-3,
//!     flags: AidingSample::REF_HEADING_VALID,
//!     ..AidingSample::default()
//! };
//! let input = aiding_input(&sample);
//! assert!(input.position.is_none());
//! assert_eq!(input.heading, HeadingAid::Reference { heading: 0.5, sigma: 1e-3 });
//! ```

use bus_schema::{AidingSample, EsgSample, ImuSample};
use esg_model::frames::Vec3;

use crate::core::inputs::{AidingInput, EsgInput, GroundVelocity, HeadingAid, ImuInput, Position};

/// The core's input of an ESG sample.
pub fn esg_input(s: &EsgSample) -> EsgInput {
    EsgInput {
        t_ns: s.t_ns,
        h1_pickoff: Vec3::from_array(s.h1_pickoff),
        case_angle: s.case_angle_rad,
        mount_azimuth: s.mount_azimuth_rad,
        mount_tilt: s.mount_tilt_rad,
        roll: s.roll_rad,
        pitch: s.pitch_rad,
        specific_force: Vec3::from_array(s.specific_force_mps2),
    }
}

/// The core's input of an aiding sample; only the parts whose validity bit is set.
pub fn aiding_input(s: &AidingSample) -> AidingInput {
    let position = s.has(AidingSample::POSITION_VALID).then_some(Position {
        lat: s.lat_rad,
        lon: s.lon_rad,
        height: s.height_m,
        sigma_m: s.position_sigma_m,
    });
    let sigma = s.ref_heading_sigma_rad;
    let heading = if s.has(AidingSample::REF_HEADING_VALID) {
        HeadingAid::Reference {
            heading: s.ref_heading_rad,
            sigma,
        }
    } else if s.has(AidingSample::COARSE_HEADING_VALID) {
        HeadingAid::Coarse {
            heading: s.ref_heading_rad,
            sigma,
        }
    } else {
        HeadingAid::None
    };
    let velocity = s
        .has(AidingSample::VELOCITY_VALID)
        .then_some(GroundVelocity {
            north: s.velocity_north_mps,
            east: s.velocity_east_mps,
        });
    AidingInput {
        t_ns: s.t_ns,
        position,
        heading,
        velocity,
    }
}

/// The core's input of an IMU sample.
pub fn imu_input(s: &ImuSample) -> ImuInput {
    ImuInput {
        t_ns: s.t_ns,
        interval_ns: s.interval_ns,
        delta_theta: Vec3::from_array(s.delta_theta_rad),
        delta_v: Vec3::from_array(s.delta_v_mps),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_valid_parts_are_taken() {
        let sample = AidingSample {
            t_ns: 7,
            lat_rad: 1.0,
            position_sigma_m: 5.0,
            ref_heading_rad: 0.5,
            ref_heading_sigma_rad: 1e-3,
            flags: AidingSample::POSITION_VALID | AidingSample::COARSE_HEADING_VALID,
            ..AidingSample::default()
        };
        let input = aiding_input(&sample);
        assert_eq!(input.t_ns, 7);
        assert_eq!(input.position.unwrap().sigma_m, 5.0);
        assert_eq!(
            input.heading,
            HeadingAid::Coarse {
                heading: 0.5,
                sigma: 1e-3
            }
        );
        let none = AidingSample { flags: 0, ..sample };
        assert_eq!(aiding_input(&none).heading, HeadingAid::None);
        assert!(aiding_input(&none).position.is_none());
    }
}
