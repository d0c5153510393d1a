//! The IMU vertical allocates nothing per working step, velocity update or heading aid: a
//! counting global allocator over the steady state of a `fog` run of the paper's motion.

mod counting;

use esg_model::frames::Vec3;
use sensors_sim::scenario::Scenario;
use sensors_sim::simulator::{SimStep, Simulator};
use ssgc_service::core::inputs::{AidingInput, EsgInput, GroundVelocity, HeadingAid, ImuInput};
use ssgc_service::core::vertical::config::{ImuGrade, VerticalConfig};
use ssgc_service::core::vertical::ImuVertical;

#[global_allocator]
static GLOBAL: counting::Counting = counting::Counting;

#[test]
fn the_vertical_allocates_nothing_per_step() {
    let before = counting::allocations();
    let b = std::hint::black_box(Box::new(1u64));
    assert!(counting::allocations() > before && *b == 1);

    let path = format!(
        "{}/../sensors-sim/tests/data/short.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(path).unwrap().replace(
        "[imu]\n",
        "[imu]\ngrade = \"fog\"\nlever_arm_m = [0, 0, 5]\n",
    );
    let sc = Scenario::from_toml_str(&text).unwrap();
    let steps: Vec<SimStep> = Simulator::new(&sc).collect();
    let cfg = VerticalConfig::for_grade(ImuGrade::Fog, [0.0, 0.0, 5.0]).unwrap();
    let mut v = ImuVertical::new(cfg, sc.site.lat_deg.to_radians(), 0.0);
    let warm = steps.len() / 2;
    let (mut allocs, mut n_updates, mut heading) = (0u64, 0u64, 0.0);
    for (i, s) in steps.iter().enumerate() {
        let before = counting::allocations();
        if let Some(imu) = &s.imu {
            v.on_imu(&ImuInput {
                t_ns: imu.t_ns,
                interval_ns: imu.interval_ns,
                delta_theta: Vec3::new(imu.delta_theta.x, imu.delta_theta.y, imu.delta_theta.z),
                delta_v: Vec3::new(imu.delta_v.x, imu.delta_v.y, imu.delta_v.z),
            });
        }
        if let Some(a) = &s.aiding {
            v.on_aiding(&AidingInput {
                t_ns: a.t_ns,
                position: None,
                heading: HeadingAid::Reference {
                    heading: a.heading,
                    sigma: a.heading_sigma,
                },
                velocity: Some(GroundVelocity {
                    north: a.velocity_ne[0],
                    east: a.velocity_ne[1],
                }),
            });
            n_updates += 1;
            heading = a.heading;
        }
        let esg = EsgInput {
            t_ns: s.esg.t_ns,
            h1_pickoff: Vec3::new(0.0, 0.0, 1.0),
            case_angle: 0.0,
            mount_azimuth: 0.0,
            mount_tilt: 0.0,
            roll: 0.0,
            pitch: 0.0,
            specific_force: Vec3::new(0.0, 0.0, 9.8),
        };
        let sol = std::hint::black_box(v.solution(&esg));
        // The reference heading stands in for the triad's.
        v.on_heading_split(heading, 1e-3, 5e-4);
        // The carried heading (docs/vertical.md §11), as a degraded step asks for it.
        std::hint::black_box((v.carried_heading(), v.carried_heading_angle()));
        if i >= warm {
            allocs += counting::allocations() - before;
        }
        assert!(sol.sigma_roll.is_finite());
    }
    assert!(v.filter().is_leveled() && n_updates > 100);
    assert!(v.filter().counters().velocity_updates > 100);
    assert_eq!(
        allocs,
        0,
        "{allocs} allocations in {} steps",
        steps.len() - warm
    );
}
