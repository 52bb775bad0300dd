//! The default scenario run in one process: the robot follows the pipe to
//! its end (the figures for the default pool: completed,
//! cross-track RMS ≤ 3 cm, heading RMS ≤ 3°, no lost events).

use pipetrack_sim::{run_inprocess, RunOptions, Scenario};

#[test]
fn default_pool_is_followed_to_the_end() {
    let sc = Scenario::builtin_default();
    let r = run_inprocess(&sc, &RunOptions::default()).unwrap();
    eprint!("{}", pipetrack_sim::format_table(std::slice::from_ref(&r)));
    assert!(r.completed, "{r:?}");
    assert!(r.cross_track_rms_m <= 0.03, "cross-track RMS {}", r.cross_track_rms_m);
    assert!(r.heading_rms_deg <= 3.0, "heading RMS {}", r.heading_rms_deg);
    assert_eq!(r.lost_events, 0);
    assert_eq!(r.losses_not_reacquired, 0);
    // It went the whole way: from x = 0.3 to within 0.3 m of x = 2.6.
    assert!(
        r.distance_along_pipe_m >= 2.3 - 0.3 - 0.01,
        "{}",
        r.distance_along_pipe_m
    );
    assert!(r.detection_hit_rate > 0.9, "{}", r.detection_hit_rate);
    assert!(r.acquired_at_s.is_some_and(|t| t < 1.0));
    // The trace has one sample per frame and the JSON has the fields.
    assert_eq!(r.trace.len() as u64, r.frames);
    let v: serde_json::Value = serde_json::from_str(&r.to_json()).unwrap();
    for key in [
        "cross_track_rms_m",
        "cross_track_max_m",
        "heading_rms_deg",
        "tracking_fraction",
        "distance_along_pipe_m",
        "completed",
        "lost_events",
        "reacquire_s_max",
        "detection_hit_rate",
    ] {
        assert!(v.get(key).is_some(), "{key}");
    }
}

#[test]
fn runs_are_reproducible() {
    let sc = Scenario::builtin_default();
    let opts = RunOptions {
        duration_s: Some(3.0),
        ..RunOptions::default()
    };
    let a = run_inprocess(&sc, &opts).unwrap();
    let b = run_inprocess(&sc, &opts).unwrap();
    assert_eq!(a.trace, b.trace);
    assert_eq!(a.frames, 91);
    assert!(!a.completed);
}
