//! One control cycle (eqs. 24-28 with the NN of eqs. 32, 38-41) and one plant
//! sample (the default 2 RK4 substeps with projection, and the 10 used
//! before), each from the same fixed state;
//! and the controller's once-a-second statistics.
//! Numbers go to docs/PERFORMANCE.md.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use nncomp::controller::control_law::Measurement;
use nncomp::experiment::Config;
use nncomp::rt::stats::CycleHistograms;
use nncomp::sim;

fn bench_cycle(c: &mut Criterion) {
    let config = Config::preset("tuned-case1").expect("preset");
    let mut plant = config.sim_plant();
    let mut law = config.control_law();
    // Run 2 s in so that the state, the integrals and the NN are not trivial.
    let mut u = nalgebra::Vector2::zeros();
    for _ in 0..2000 {
        u = sim::closed_loop_step(&config, &mut plant, &mut law)
            .expect("closed loop")
            .out
            .u;
    }
    let s = *plant.state();
    let meas = Measurement {
        t_s: s.t_s,
        q: s.q,
        dq: s.dq,
        lambda: s.lambda,
    };
    let desired = config.trajectory.at(s.t_s);

    c.bench_function("control_cycle_with_nn", |b| {
        b.iter_batched_ref(
            || law.clone(),
            |law| {
                black_box(
                    law.update(black_box(&meas), black_box(&desired))
                        .expect("law"),
                )
            },
            BatchSize::SmallInput,
        )
    });

    let mut no_nn_config = config.clone();
    no_nn_config.controller.nn.enabled = false;
    let law_no_nn = no_nn_config.control_law();
    c.bench_function("control_cycle_without_nn", |b| {
        b.iter_batched_ref(
            || law_no_nn.clone(),
            |law| {
                black_box(
                    law.update(black_box(&meas), black_box(&desired))
                        .expect("law"),
                )
            },
            BatchSize::SmallInput,
        )
    });

    assert_eq!(config.plant.substeps, 2, "the default");
    c.bench_function("plant_sample_default_2_substeps", |b| {
        b.iter_batched_ref(
            || plant.clone(),
            |plant| {
                plant.step(black_box(&u)).expect("plant");
            },
            BatchSize::SmallInput,
        )
    });
    let mut ten = config.clone();
    ten.plant.substeps = 10;
    let mut plant10 = ten.sim_plant();
    plant10.set_motion(plant.state().q, plant.state().dq);
    c.bench_function("plant_sample_10_substeps", |b| {
        b.iter_batched_ref(
            || plant10.clone(),
            |plant| {
                plant.step(black_box(&u)).expect("plant");
            },
            BatchSize::SmallInput,
        )
    });
}

/// The controller's once-a-second statistics: percentiles of the window's
/// eight histograms (1000 cycles recorded in each), then their reset. It
/// runs on the loop's thread after that cycle's command is published.
/// One cycle of the law for a 6-joint arm (the built-in UR5, equal to
/// example-robot-data's, pressing 10 N on a table, its NN on), from a state
/// 2 s into the run; and one plant sample of it (2 RK4 substeps with
/// projection).
fn bench_six_joint_cycle(c: &mut Criterion) {
    let config = Config::preset("tuned-case1").expect("preset");
    let mut ur5 = nncomp::arm_loop::ur5_on_a_table(
        &config.controller,
        &config.run,
        nncomp::trajectory::PathShape::Circle,
        0.05,
        10.0,
    )
    .expect("the UR5 on a table");
    let mut u = nalgebra::SVector::<f64, 6>::zeros();
    for _ in 0..2000 {
        u = ur5.step().expect("UR5 cycle").out.u;
    }
    let s = *ur5.plant.state();
    let meas = Measurement {
        t_s: s.t_s,
        q: s.q,
        dq: s.dq,
        lambda: s.lambda,
    };
    let desired = nncomp::plane_motion::DesiredMotion::at(&ur5.controller.motion, s.t_s);
    c.bench_function("ur5_control_cycle_with_nn", |b| {
        b.iter_batched_ref(
            || ur5.controller.law.clone(),
            |law| {
                black_box(
                    law.update(black_box(&meas), black_box(&desired))
                        .expect("law"),
                )
            },
            BatchSize::SmallInput,
        )
    });
    c.bench_function("ur5_plant_sample_2_substeps", |b| {
        b.iter_batched_ref(
            || ur5.plant.clone(),
            |plant| {
                black_box(plant.step(black_box(&u)).expect("step"));
            },
            BatchSize::SmallInput,
        )
    });
}

fn bench_window_statistics(c: &mut Criterion) {
    let mut filled = CycleHistograms::default();
    for k in 0..1000u64 {
        let v = 1000 + (k * 7919) % 50_000;
        filled.wake_lateness.record_ns(10 * v);
        filled.execution.record_ns(v);
        filled.state_age.record_ns(900_000 + v);
        filled.round_trip.record_ns(999_000 + v);
        filled.period.record_ns(999_000 + v);
        filled.phase_receive.record_ns(v / 3);
        filled.phase_law.record_ns(v / 3);
        filled.phase_publish.record_ns(v / 3);
    }
    c.bench_function("window_statistics_summary_and_reset", |b| {
        b.iter_batched_ref(
            || filled.clone(),
            |h| {
                black_box(h.summary());
                h.reset();
            },
            BatchSize::LargeInput,
        )
    });
}

criterion_group!(
    benches,
    bench_cycle,
    bench_six_joint_cycle,
    bench_window_statistics
);
criterion_main!(benches);
