//! Sensor readings and truth → bus payloads (angles wrapped into their ranges). One mapping,
//! used by the publishing process and by in-process runs alike, so both feed the service the
//! same numbers.

use bus_schema::{wrap_two_pi, AidingSample, EsgSample, ImuSample, TruthSample};
use esg_model::earth::wrap_pi;

use crate::imu::ImuReading;
use crate::sensors::{AidingReading, EsgReading, HeadingKind};
use crate::truth::TruthEpoch;

/// The ESG sample of a reading (`seq` and `publish_mono_ns` are set when it is published).
pub fn esg_sample(r: &EsgReading) -> EsgSample {
    EsgSample {
        t_ns: r.t_ns,
        h1_pickoff: r.h1_pickoff.to_array(),
        case_angle_rad: wrap_two_pi(r.case_angle),
        mount_azimuth_rad: wrap_two_pi(r.mount_azimuth),
        mount_tilt_rad: r.mount_tilt,
        roll_rad: wrap_pi(r.roll),
        pitch_rad: r.pitch,
        specific_force_mps2: r.specific_force.to_array(),
        flags: EsgSample::SIMULATED,
        ..EsgSample::default()
    }
}

/// The aiding sample of a reading: the position and velocity are always valid; the heading is a reference
/// or a coarse one per [`HeadingKind`], or absent.
pub fn aiding_sample(r: &AidingReading) -> AidingSample {
    let heading_flag = match r.heading_kind {
        HeadingKind::Reference => AidingSample::REF_HEADING_VALID,
        HeadingKind::Coarse => AidingSample::COARSE_HEADING_VALID,
        HeadingKind::Unavailable => 0,
    };
    AidingSample {
        t_ns: r.t_ns,
        lat_rad: r.lat,
        lon_rad: wrap_pi(r.lon),
        height_m: r.height,
        position_sigma_m: r.position_sigma_m,
        ref_heading_rad: wrap_two_pi(r.heading),
        ref_heading_sigma_rad: r.heading_sigma,
        velocity_north_mps: r.velocity_ne[0],
        velocity_east_mps: r.velocity_ne[1],
        flags: AidingSample::POSITION_VALID | AidingSample::VELOCITY_VALID | heading_flag,
        ..AidingSample::default()
    }
}

/// The IMU sample of a reading.
pub fn imu_sample(r: &ImuReading) -> ImuSample {
    ImuSample {
        t_ns: r.t_ns,
        interval_ns: r.interval_ns,
        delta_theta_rad: r.delta_theta.into(),
        delta_v_mps: r.delta_v.into(),
        flags: ImuSample::SIMULATED,
        ..ImuSample::default()
    }
}

/// The truth sample of an epoch.
pub fn truth_sample(e: &TruthEpoch) -> TruthSample {
    TruthSample {
        t_ns: e.t_ns,
        heading_rad: wrap_two_pi(e.heading),
        pitch_rad: e.pitch,
        roll_rad: wrap_pi(e.roll),
        lat_rad: e.lat,
        lon_rad: wrap_pi(e.lon),
        h1_inertial: e.h1_inertial.to_array(),
        coefficients_deg_h: e.coefficients_deg_h,
        misalignment_rad: e.misalignment_rad,
        c_enh_deg_h: e.c_enh_deg_h,
        ..TruthSample::default()
    }
}
