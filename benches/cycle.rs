//! One control cycle (eqs. 24-28 with the NN of eqs. 32, 38-41) and one plant
//! sample (10 RK4 substeps with projection), each from the same fixed state.
//! Numbers go to docs/PERFORMANCE.md.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use nncomp::config::Config;
use nncomp::control_law::Measurement;
use nncomp::{setup, sim};

fn bench_cycle(c: &mut Criterion) {
    let config = Config::preset("tuned-case1").expect("preset");
    let mut plant = setup::plant(&config);
    let mut law = setup::control_law(&config);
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
    let law_no_nn = setup::control_law(&no_nn_config);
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

    c.bench_function("plant_sample_10_substeps", |b| {
        b.iter_batched_ref(
            || plant.clone(),
            |plant| {
                plant.step(black_box(&u)).expect("plant");
            },
            BatchSize::SmallInput,
        )
    });
}

criterion_group!(benches, bench_cycle);
criterion_main!(benches);
