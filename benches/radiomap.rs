//! Radio-map benchmarks (issue 2, item 8):
//! - the exact 500 × 300 map of the paper world (LOS classes and closed-form mean SNR*);
//! - the Monte Carlo map's fading realisations per second on one core, next to drawing the
//!   same random variates alone (same generator, same per-cell streams), so the overhead of
//!   the map (SNR* per draw, running mean and variance, LOS and distances per cell) shows;
//! - the fit of eq. snr_max_est to the exact map in both domains.
//!
//! The machine is shared, so besides wall time the `*_cpu` benchmarks measure the CPU time of
//! the one thread doing the work (a one-thread rayon pool), which other processes disturb far
//! less than wall time.
use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use irsbot::internals::fit::fit_map;
use irsbot::internals::radio::FadingStats;
use irsbot::internals::radiomap::{build_exact, build_monte_carlo, cell_rng};
use irsbot::internals::world::{FitDomain, Overrides, World};

fn paper(resolution: f64, m: i64) -> World {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("worlds/paper.toml");
    let text = std::fs::read_to_string(&path).expect("paper world");
    let text = text.replace(
        "resolution_m = 0.1",
        &format!("resolution_m = {resolution}"),
    );
    World::from_str_named(&text, &path)
        .expect("valid")
        .with_overrides(&Overrides {
            irs_elements: Some(m),
            ..Default::default()
        })
        .expect("valid")
}

/// CPU time consumed by the calling thread so far.
fn thread_cpu() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_THREAD_CPUTIME_ID is supported on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

/// A one-thread rayon pool.
fn one_thread() -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool")
}

/// CPU time of `iters` runs of `f` on the one thread of `pool`.
fn cpu_time_on(pool: &rayon::ThreadPool, iters: u64, f: impl Fn() + Send + Sync) -> Duration {
    pool.install(|| {
        let t0 = thread_cpu();
        for _ in 0..iters {
            f();
        }
        thread_cpu() - t0
    })
}

fn exact(c: &mut Criterion) {
    let w = paper(0.1, 64);
    let mut g = c.benchmark_group("exact_map");
    g.throughput(Throughput::Elements(150_000));
    g.bench_function("paper_500x300_m64", |b| {
        b.iter(|| black_box(build_exact(&w)))
    });
    let one = one_thread();
    g.bench_function("paper_500x300_m64_one_core_cpu", |b| {
        b.iter_custom(|iters| {
            cpu_time_on(&one, iters, || {
                black_box(build_exact(&w));
            })
        })
    });
    g.finish();
}

fn monte_carlo(c: &mut Criterion) {
    let one = one_thread();
    for m in [16i64, 64, 128] {
        // 10 × 6 cells of 5 m, 500 draws each: 30 000 realisations per iteration.
        let w = paper(5.0, m);
        let (nx, ny) = w.map_cells();
        let cells = nx * ny;
        let draws = 500usize;
        let n = w.access_point.antennas;
        let mut g = c.benchmark_group(format!("monte_carlo_m{m}"));
        g.throughput(Throughput::Elements((cells * draws) as u64));
        g.sample_size(30);
        g.bench_function("map_one_core_cpu", |b| {
            b.iter_custom(|iters| {
                cpu_time_on(&one, iters, || {
                    black_box(build_monte_carlo(&w, draws, 7, None));
                })
            })
        });
        g.bench_function("draws_alone_one_core_cpu", |b| {
            b.iter_custom(|iters| {
                cpu_time_on(&one, iters, || {
                    let mut acc = 0.0;
                    for cell in 0..cells as u64 {
                        let mut rng = cell_rng(7, cell);
                        for _ in 0..draws {
                            let f = FadingStats::draw(&mut rng, m as usize, n);
                            acc += f.hr_l1 + f.proj_abs + f.hd_norm2;
                        }
                    }
                    black_box(acc);
                })
            })
        });
        g.finish();
    }
}

fn fit(c: &mut Criterion) {
    let w = paper(0.1, 64);
    let map = build_exact(&w);
    let mut g = c.benchmark_group("fit_paper_500x300_m64");
    g.sample_size(10);
    g.bench_function("db", |b| {
        b.iter(|| black_box(fit_map(&w, &map, FitDomain::Db)))
    });
    g.bench_function("linear", |b| {
        b.iter(|| black_box(fit_map(&w, &map, FitDomain::Linear)))
    });
    g.finish();
}

criterion_group!(benches, exact, monte_carlo, fit);
criterion_main!(benches);
