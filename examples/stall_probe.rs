//! Does analysing a big mesh stall the app? Headless, no GPU:
//!
//! ```sh
//! cargo run --release --example stall_probe
//! ```
//!
//! A torus of 524 288 vertices (1 048 576 triangles), built in code, is drawn with
//! [`SaliencyHighlight`], so the plugin snapshots it, computes curvature and saliency on
//! its background pool and inserts the attributes. Frames are paced at 60 Hz, as a
//! vsynced game would be; a frame's time is the time spent in `App::update` (the main
//! schedule: this app has no render sub-app).
//!
//! The schedules run on Bevy's single-threaded executor, so a frame's time is the main
//! thread's own work plus whatever takes its core from it, which is what the analysis
//! could do. With the multi-threaded executor (`--multi-threaded`), frames also wait for
//! Bevy's compute-pool thread to be woken; on a 2-vCPU virtual machine that adds 1–6 ms to
//! random frames, idle ones included, and the worst frame then measures the machine
//! rather than the plugin (see `docs/plugin.md`).
//!
//! The last line reads
//! `stall: idle_max_ms=<A> analysing_max_ms=<B> analysis_ms=<C> frames=<N>`:
//! the worst frame while idle (before the style is attached and after the analysis), the
//! worst frame while the analysis ran, the analysis wall time (style attached → ready
//! message) and the frames run meanwhile. The probe passes when B < C / 4,
//! B ≤ max(3 A, 4 ms) and N ≥ 10; it exits with status 1 otherwise. The 4 ms floor is a
//! quarter of a 60 Hz frame, which no player sees as a stall: comparing two single worst
//! frames on a shared 2-core machine would otherwise fail on scheduler noise alone.
//!
//! `--no-threads` forces the thread-free analysis (`AnalysisExecution::MainThread`, what
//! wasm32 gets): the snapshot as before, then the whole analysis inside one frame, as the
//! main-thread mode does not divide a mesh. The line has the same format; its
//! `analysing_max_ms` is then that one frame, which is the point of the measurement, so in
//! that mode the probe instead requires every *other* frame of the analysis to meet
//! B ≤ max(3 A, 4 ms), exactly one frame to have run the analysis, and N ≥ 10.
//!
//! `--screenshot <PNG>` is accepted for consistency with the other examples; this probe
//! renders nothing, so it only prints a note.

use std::time::{Duration, Instant};

use bevy::ecs::schedule::{ScheduleLabel, SingleThreadedExecutor};
use bevy::mesh::MeshPlugin;
use bevy::prelude::*;
use bevy_xtoon::XToonPlugin;
use bevy_xtoon::analysis::{
    AnalysisExecution, AnalysisStats, AnalysisStatus, MeshAnalysisMessage, MeshAnalysisRegistry,
};
use bevy_xtoon::geometry::shapes;
use bevy_xtoon::style::SaliencyHighlight;
use xtoon_dev::showcase::triangle_mesh;

/// A frame this much longer than the idle worst is still no visible stall: a quarter of a
/// 60 Hz frame.
const STALL_FLOOR: Duration = Duration::from_millis(4);

const FRAME: Duration = Duration::from_micros(16_667);
const WARMUP_FRAMES: usize = 60;
const IDLE_FRAMES: usize = 240;
const TIMEOUT: Duration = Duration::from_secs(600);

#[derive(Resource, Default)]
struct Outcome(Option<MeshAnalysisMessage>);

fn watch(mut reader: MessageReader<MeshAnalysisMessage>, mut outcome: ResMut<Outcome>) {
    if let Some(message) = reader.read().last() {
        outcome.0 = Some(message.clone());
    }
}

/// Runs one paced frame; returns its `App::update` time.
fn frame(app: &mut App) -> Duration {
    let start = Instant::now();
    app.update();
    let spent = start.elapsed();
    if let Some(rest) = FRAME.checked_sub(spent) {
        std::thread::sleep(rest);
    }
    spent
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// Median, 90th and 99th percentile of sorted frame times.
fn percentiles(sorted: &[Duration]) -> String {
    let at = |q: f64| ms(sorted[((sorted.len() - 1) as f64 * q).round() as usize]);
    format!(
        "p50 {:.3} ms, p90 {:.3} ms, p99 {:.3} ms",
        at(0.5),
        at(0.9),
        at(0.99)
    )
}

fn main() {
    let mut args = std::env::args().skip(1);
    let mut multi_threaded = false;
    let mut no_threads = false;
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--multi-threaded" => multi_threaded = true,
            "--no-threads" => no_threads = true,
            "--screenshot" => match args.next() {
                Some(path) => println!(
                    "note: stall_probe is headless and renders nothing; --screenshot {path} ignored"
                ),
                None => {
                    eprintln!("--screenshot needs a PNG path");
                    std::process::exit(2);
                }
            },
            other => {
                eprintln!(
                    "unknown argument `{other}`; usage: stall_probe [--multi-threaded] [--no-threads] [--screenshot <PNG>]"
                );
                std::process::exit(2);
            }
        }
    }

    let built = Instant::now();
    let torus = shapes::torus(1.0, 0.4, 1024, 512);
    let mesh = triangle_mesh(&torus.positions, &torus.indices);
    println!(
        "mesh: {} vertices, {} triangles (built in {:.0} ms)",
        torus.positions.len(),
        torus.indices.len() / 3,
        ms(built.elapsed())
    );

    let mut app = App::new();
    app.add_plugins((MinimalPlugins, AssetPlugin::default(), MeshPlugin))
        .add_plugins(
            XToonPlugin::default().with_analysis_execution(if no_threads {
                AnalysisExecution::MainThread
            } else {
                AnalysisExecution::Auto
            }),
        )
        .init_resource::<Outcome>()
        .add_systems(Last, watch);
    if !multi_threaded {
        for schedule in [
            First.intern(),
            PreUpdate.intern(),
            RunFixedMainLoop.intern(),
            FixedFirst.intern(),
            FixedPreUpdate.intern(),
            FixedUpdate.intern(),
            FixedPostUpdate.intern(),
            FixedLast.intern(),
            Update.intern(),
            PostUpdate.intern(),
            Last.intern(),
        ] {
            app.edit_schedule(schedule, |schedule| {
                schedule.set_executor(SingleThreadedExecutor::new());
            });
        }
    }
    println!(
        "executor: {}; analysis: {}",
        if multi_threaded {
            "multi-threaded"
        } else {
            "single-threaded"
        },
        if no_threads {
            "main thread (--no-threads)"
        } else {
            "own threads"
        }
    );
    let handle = app.world_mut().resource_mut::<Assets<Mesh>>().add(mesh);
    let entity = app.world_mut().spawn(Mesh3d(handle.clone())).id();

    for _ in 0..WARMUP_FRAMES {
        frame(&mut app);
    }
    let mut idle_max = Duration::ZERO;
    let mut idle_times = Vec::with_capacity(IDLE_FRAMES);
    for _ in 0..IDLE_FRAMES {
        let spent = frame(&mut app);
        idle_times.push(spent);
        idle_max = idle_max.max(spent);
    }
    idle_times.sort();
    let idle_before = idle_max;

    app.world_mut()
        .entity_mut(entity)
        .insert(SaliencyHighlight::default());
    let started = Instant::now();
    let mut analyzing_max = Duration::ZERO;
    let mut frames = 0usize;
    let mut snapshot_frames = 0usize;
    let mut analyzing_times = Vec::new();
    // Worst frame per stage the frame started in: attach, snapshot, task, insert.
    let mut stage_max = [Duration::ZERO; 4];
    let mut stage = 0;
    // --no-threads: the frame that ran the analysis, and the worst of all the others.
    let mut analysis_frames = 0usize;
    let mut analysis_frame = Duration::ZERO;
    let mut other_max = Duration::ZERO;
    let outcome = loop {
        let runs_before = app.world().resource::<AnalysisStats>().main_thread_runs;
        let spent = frame(&mut app);
        analyzing_max = analyzing_max.max(spent);
        analyzing_times.push(spent);
        frames += 1;
        if app.world().resource::<AnalysisStats>().main_thread_runs > runs_before {
            analysis_frames += 1;
            analysis_frame = analysis_frame.max(spent);
        } else {
            other_max = other_max.max(spent);
        }
        if let Some(message) = app.world_mut().resource_mut::<Outcome>().0.take() {
            stage_max[3] = stage_max[3].max(spent);
            break Some((message, started.elapsed()));
        }
        stage_max[stage] = stage_max[stage].max(spent);
        stage = match app
            .world()
            .resource::<MeshAnalysisRegistry>()
            .status(handle.id())
        {
            Some(AnalysisStatus::Snapshot) => {
                snapshot_frames += 1;
                1
            }
            Some(AnalysisStatus::Running) => 2,
            _ => stage,
        };
        if started.elapsed() > TIMEOUT {
            break None;
        }
    };
    let Some((message, analysis)) = outcome else {
        eprintln!("the analysis did not finish within {TIMEOUT:?}");
        std::process::exit(1);
    };
    let task_time = match &message {
        MeshAnalysisMessage::Ready { elapsed, .. } => *elapsed,
        MeshAnalysisMessage::Failed { error, .. } => {
            eprintln!("the analysis failed: {error}");
            std::process::exit(1);
        }
    };

    let mut idle_after = Duration::ZERO;
    for _ in 0..IDLE_FRAMES {
        idle_after = idle_after.max(frame(&mut app));
    }
    idle_max = idle_max.max(idle_after);

    println!(
        "idle: worst frame {:.3} ms before ({}), {:.3} ms after the analysis",
        ms(idle_before),
        percentiles(&idle_times),
        ms(idle_after)
    );
    analyzing_times.sort();
    println!(
        "analysis: {:.0} ms wall ({:.0} ms in the task, {} snapshot frames), {} frames, worst {:.3} ms ({})",
        ms(analysis),
        ms(task_time),
        snapshot_frames,
        frames,
        ms(analyzing_max),
        percentiles(&analyzing_times)
    );
    println!(
        "worst frame by stage: attach {:.3} ms, snapshot {:.3} ms, task running {:.3} ms, insert {:.3} ms",
        ms(stage_max[0]),
        ms(stage_max[1]),
        ms(stage_max[2]),
        ms(stage_max[3])
    );
    let enough = frames >= 10;
    let passed = if no_threads {
        let relative = other_max <= (idle_max * 3).max(STALL_FLOOR);
        let one = analysis_frames == 1;
        println!(
            "main thread: the analysis frame {:.3} ms, worst other frame {:.3} ms",
            ms(analysis_frame),
            ms(other_max)
        );
        println!(
            "criteria (--no-threads): one analysis frame: {one}; other frames <= max(3 x idle, 4 ms): {relative}; >= 10 frames: {enough}"
        );
        one && relative && enough
    } else {
        let quarter = analyzing_max < analysis / 4;
        let relative = analyzing_max <= (idle_max * 3).max(STALL_FLOOR);
        println!(
            "criteria: worst < analysis/4: {quarter}; worst <= max(3 x idle, 4 ms): {relative}; >= 10 frames: {enough}"
        );
        quarter && relative && enough
    };
    println!(
        "stall: idle_max_ms={:.3} analysing_max_ms={:.3} analysis_ms={:.1} frames={}",
        ms(idle_max),
        ms(analyzing_max),
        ms(analysis),
        frames
    );
    if !passed {
        std::process::exit(1);
    }
}
