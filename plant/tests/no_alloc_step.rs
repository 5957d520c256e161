//! A whole control period allocates nothing once the walk is under way: `Plant::step` (contact,
//! friction, support switching) and the walking law (`walk` preset: the VLA terms, the gait,
//! the ψ gate), counted by a global allocator over two seconds of walking that cross support
//! switches.

use measure::alloc_count::{allocations, Counting};

use ipc::config::ConfigFile;
use laws::{ControlLaw, Vla, VlaConfig};
use model::Humanoid;
use plant::eval::{head_in_world, Mocap};
use sim::{Plant, PlantConfig};

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn a_walking_control_period_with_contact_does_not_allocate() {
    let file = ConfigFile::load("walk").expect("preset");
    let cfg: PlantConfig = file.section("plant").expect("plant");
    let vla: VlaConfig = controller::config::ControllerConfig::from_table(&file.controller)
        .expect("controller")
        .vla;
    let vision: camera::CameraConfig = file.section("camera").expect("camera");
    let humanoid = Humanoid::default_model().expect("model");
    let mut plant = Plant::new(humanoid.clone(), cfg).expect("plant");
    let mut law = Vla::new(humanoid, vla, &file.scene).expect("law");
    let mocap = Mocap::new(&vision, &file.scene);
    let period = |plant: &mut Plant, law: &mut Vla, k: u64| {
        let state = plant.state_message(0, k);
        let psi = mocap.psi(&head_in_world(plant), k, state.t_sim);
        let obs = laws::wire::observation(&state, Some(&psi)).expect("observation");
        let tau = law.torque(&obs);
        plant.step(&tau).expect("step").switched
    };
    // Warm-up: the first step and the first switch size what they keep.
    let mut k = 0;
    let mut switches = 0;
    while switches < 2 {
        switches += u32::from(period(&mut plant, &mut law, k));
        k += 1;
        assert!(k < 5000, "no support switch in 5 s");
    }
    let before = allocations();
    let mut crossed = 0;
    for _ in 0..2000 {
        crossed += u32::from(period(&mut plant, &mut law, k));
        k += 1;
    }
    let count = allocations() - before;
    assert!(
        plant.state.fall.is_none(),
        "the walk fell: {:?}",
        plant.state.fall
    );
    assert!(
        crossed >= 2,
        "the measured stretch should cross support switches: {crossed}"
    );
    assert_eq!(
        count, 0,
        "{count} heap allocations in 2000 walking control periods"
    );
}
