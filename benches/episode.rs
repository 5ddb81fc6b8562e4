//! Closed-loop episodes on the paper world: the whole `irsbot run` pipeline (exact map, fit,
//! plan, simulation, recording), the episode alone (with and without recording), and one
//! physics step of the rapier2d scene; and one episode of the factory world (issue 20).

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use irsbot::internals::fit::fit_map;
use irsbot::internals::geometry::Vec2;
use irsbot::internals::plan::Problem;
use irsbot::internals::plan::{plan, PlanOptions};
use irsbot::internals::radiomap::build_exact;
use irsbot::internals::record::Recorder;
use irsbot::internals::sim::{run_episode, EpisodeOptions, PhysicsScene};
use irsbot::internals::world::World;
use irsbot::pipeline;

fn paper() -> World {
    World::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/paper.toml")).expect("paper")
}

fn bench(c: &mut Criterion) {
    let world = paper();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-episode");
    std::fs::create_dir_all(&dir).expect("dir");
    let out = dir.join("paper.mcap");

    let mut g = c.benchmark_group("episode");
    g.sample_size(10);
    g.bench_function("paper_pipeline_map_fit_plan_sim_record", |b| {
        b.iter(|| {
            let _ = std::fs::remove_file(&out);
            let opts = pipeline::Options {
                episode: pipeline::EpisodeConfig {
                    recording: Some(out.clone()),
                    ..Default::default()
                },
                ..Default::default()
            };
            black_box(pipeline::run(&world, &opts).expect("run"))
        })
    });

    let map = build_exact(&world);
    let fit = fit_map(&world, &map, world.radio_map.fit_domain);
    let problem = Problem::from_world(&world);
    let the_plan = plan(&problem, fit.model, &PlanOptions::paper());
    assert!(the_plan.feasible());
    g.bench_function("paper_plan_only", |b| {
        b.iter(|| black_box(plan(&problem, fit.model, &PlanOptions::paper())))
    });
    g.bench_function("paper_sim_and_record", |b| {
        b.iter(|| {
            let _ = std::fs::remove_file(&out);
            let mut rec = Recorder::create(&out).expect("recorder");
            rec.write_maps(&map);
            rec.write_plan(&the_plan, 0.05);
            let ep = run_episode(
                &world,
                &the_plan.waypoints,
                &EpisodeOptions::default(),
                &mut rec,
            )
            .expect("episode");
            rec.finish().expect("finish");
            black_box(ep)
        })
    });
    g.sample_size(20);
    g.bench_function("paper_sim_only", |b| {
        b.iter(|| {
            black_box(
                run_episode(
                    &world,
                    &the_plan.waypoints,
                    &EpisodeOptions::default(),
                    &mut (),
                )
                .expect("episode"),
            )
        })
    });
    g.finish();

    // The physics step alone: 1000 steps (5 s) of a fresh scene with a constant 30 N push
    // along y = 15.5 (free of obstacles); divide by 1000 for one step.
    let mut g = c.benchmark_group("physics");
    g.bench_function("paper_1000_steps", |b| {
        b.iter_batched(
            || PhysicsScene::new(&world, Vec2::new(9.5, 15.5)),
            |mut scene| {
                for _ in 0..1000 {
                    black_box(scene.step(Vec2::new(30.0, 0.0)));
                }
                scene
            },
            BatchSize::SmallInput,
        )
    });
    g.finish();
}

/// Issue 20: one factory episode (30 s, 11 blockers, the disturbed robot with noisy
/// localisation, the safety layer on), open loop, without recording; the plan is made once.
/// The seed changes per iteration (cycling over 64), so the physics and blockers vary as in a
/// sweep.
fn factory(c: &mut Criterion) {
    let world = World::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/factory.toml"))
        .expect("factory");
    let radio = pipeline::RadioStage::build_for(
        &world,
        irsbot::internals::rate_model::RateModelKind::LosAware,
        false,
    );
    let stage = pipeline::PlanStage::build(
        &world,
        &radio,
        &PlanOptions::default(),
        &irsbot::QosOptions::default(),
    );
    assert!(stage.plan().feasible());
    let mut g = c.benchmark_group("scenarios_issue20");
    g.sample_size(20);
    let mut seed = 0u64;
    g.bench_function("factory_episode_safety_on", |b| {
        b.iter(|| {
            seed = (seed + 1) % 64;
            let cfg = pipeline::EpisodeConfig {
                seed: Some(seed),
                ..Default::default()
            };
            black_box(pipeline::simulate(&world, &radio, &stage, &cfg).expect("episode"))
        })
    });
    g.finish();
}

criterion_group!(benches, bench, factory);
criterion_main!(benches);
