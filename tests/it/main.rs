//! The integration tests, one binary: a module per concern (the world format, geometry,
//! radio, planner, simulation, recording, the pipeline and the command line). One binary links
//! rapier, clarabel, plotters and foxglove once instead of thirty times.
//!
//! Run one module with `cargo test --test it MODULE::` (for example `cargo test --test it
//! regression::`).

mod architecture;
mod bad_worlds;
mod blend;
mod determinism;
mod episode_cli;
mod falsify;
mod faults;
mod fit_per_class;
mod foxglove_scenarios;
mod foxglove_views;
mod fuzz_world;
mod geometry;
mod json_schema;
mod long_horizon;
mod pipeline_random_worlds;
mod plan_certificate;
mod plan_cli;
mod plan_common;
mod plan_corner_cut;
mod plan_cpu_profile;
mod plan_driven_path;
mod plan_graph;
mod plan_lagrangian;
mod plan_los_aware;
mod plan_properties;
mod plan_random_worlds;
mod plan_results;
mod plan_solver_faults;
mod plan_trust_region;
mod qos_ahead;
mod qos_coherence;
mod qos_confidence;
mod qos_margin;
mod radio_beamforming;
mod radio_cli;
mod radio_findings;
mod radio_map;
mod radio_montecarlo;
mod regression;
mod replan;
mod shadow;
mod shadow_world;
mod sim_episode;
mod sim_motor;
mod sim_physics;
mod sim_record;
mod stats_bounds;
mod study_figures;
mod study_frontier;
mod summary_rows;
mod sweep_cli;
mod world_units;
mod world_validation;
