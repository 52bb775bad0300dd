//! The JSON Schemas of the recorded channels (MCAP schema encoding
//! `jsonschema`). The two `foxglove.*` schemas follow Foxglove's published
//! message definitions (JSON encoding: `bytes` as base64 strings, times as
//! `{sec, nsec}`), so Foxglove's image panel shows the frames with their
//! annotations; the `pipetrack.*` schemas describe the recorder's JSON of
//! each message struct (field meanings in `common/`).

/// `foxglove.CompressedImage`.
pub const COMPRESSED_IMAGE: &str = r#"{
  "title": "foxglove.CompressedImage",
  "description": "A compressed image",
  "type": "object",
  "properties": {
    "timestamp": {"type": "object", "title": "time", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}},
    "frame_id": {"type": "string"},
    "data": {"type": "string", "contentEncoding": "base64"},
    "format": {"type": "string"}
  }
}"#;

/// `foxglove.RawImage`.
pub const RAW_IMAGE: &str = r#"{
  "title": "foxglove.RawImage",
  "description": "A raw image",
  "type": "object",
  "properties": {
    "timestamp": {"type": "object", "title": "time", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}},
    "frame_id": {"type": "string"},
    "width": {"type": "integer", "minimum": 0},
    "height": {"type": "integer", "minimum": 0},
    "encoding": {"type": "string", "description": "rgb8, bgr8 or mono8"},
    "step": {"type": "integer", "minimum": 0, "description": "bytes per row"},
    "data": {"type": "string", "contentEncoding": "base64"}
  }
}"#;

/// `foxglove.ImageAnnotations` (points annotations only are written).
pub const IMAGE_ANNOTATIONS: &str = r##"{
  "title": "foxglove.ImageAnnotations",
  "description": "Array of annotations for a 2D image",
  "type": "object",
  "properties": {
    "circles": {"type": "array", "items": {"type": "object"}},
    "points": {"type": "array", "items": {
      "type": "object",
      "title": "foxglove.PointsAnnotation",
      "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "type": {"type": "integer", "description": "0 UNKNOWN, 1 POINTS, 2 LINE_LOOP, 3 LINE_STRIP, 4 LINE_LIST"},
        "points": {"type": "array", "items": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}}}},
        "outline_color": {"$ref": "#/$defs/color"},
        "outline_colors": {"type": "array", "items": {"$ref": "#/$defs/color"}},
        "fill_color": {"$ref": "#/$defs/color"},
        "thickness": {"type": "number"}
      }
    }},
    "texts": {"type": "array", "items": {"type": "object"}}
  },
  "$defs": {"color": {"type": "object", "properties": {"r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"}, "a": {"type": "number"}}}}
}"##;

/// `pipetrack.Detection`.
pub const DETECTION: &str = r#"{
  "title": "pipetrack.Detection",
  "description": "The vision stage's result for one frame (docs/CONVENTIONS.md)",
  "type": "object",
  "properties": {
    "seq": {"type": "integer"}, "timestamp_ns": {"type": "integer", "description": "capture time, CLOCK_MONOTONIC"},
    "width": {"type": "integer"}, "height": {"type": "integer"}, "found": {"type": "boolean"},
    "edges": {"type": "array", "items": {"type": "array", "items": {"type": "number"}, "minItems": 4, "maxItems": 4}, "description": "[x1, y1, x2, y2] of each edge, pixels"},
    "angle_deg": {"type": "number"}, "offset_px": {"type": "number"}, "width_px": {"type": "number"},
    "confidence": {"type": "number"}, "timings_us": {"type": "object", "additionalProperties": {"type": "number"}},
    "hint": {"type": "object", "description": "the search hint the detector was given (valid false: none)"}
  }
}"#;

/// `pipetrack.TrackState`.
pub const TRACK_STATE: &str = r#"{
  "title": "pipetrack.TrackState",
  "description": "The tracker's filtered state for one frame",
  "type": "object",
  "properties": {
    "seq": {"type": "integer"}, "timestamp_ns": {"type": "integer"},
    "status": {"type": "string", "enum": ["lost", "acquiring", "tracking", "coasting"]},
    "measured": {"type": "boolean"}, "frames_since_measurement": {"type": "integer"},
    "seconds_since_measurement": {"type": "number"}, "rejected_total": {"type": "integer"},
    "angle_deg": {"type": "number"}, "offset_px": {"type": "number"}, "width_px": {"type": "number"},
    "angle_rate_dps": {"type": "number"}, "offset_rate_pxps": {"type": "number"}, "width_rate_pxps": {"type": "number"},
    "covariance_diag": {"type": "array", "items": {"type": "number"}},
    "innovation": {"type": "array", "items": {"type": "number"}}, "mahalanobis_d2": {"type": "number"},
    "hint": {"type": "object"}
  }
}"#;

/// `pipetrack.MotionCommand`.
pub const MOTION_COMMAND: &str = r#"{
  "title": "pipetrack.MotionCommand",
  "description": "The motion stage's output for one frame",
  "type": "object",
  "properties": {
    "seq": {"type": "integer"}, "timestamp_ns": {"type": "integer"},
    "mode": {"type": "string", "enum": ["stop", "follow", "hold", "search"]},
    "saturated": {"type": "boolean"}, "wrench_scale": {"type": "number"},
    "heading_error_rad": {"type": "number"}, "cross_track_m": {"type": "number"},
    "demand": {"type": "object", "properties": {"surge_mps": {"type": "number"}, "sway_mps": {"type": "number"}, "yaw_rate_rps": {"type": "number"}}},
    "legs": {"type": "array", "items": {"type": "object", "properties": {"hip_yaw_rad": {"type": "number"}, "nozzle_pitch_rad": {"type": "number"}, "thrust_n": {"type": "number"}}}}
  }
}"#;

/// `pipetrack.LegStatus`.
pub const LEG_STATUS: &str = r#"{
  "title": "pipetrack.LegStatus",
  "description": "The serial link and the leg controller as the motion stage sees them",
  "type": "object",
  "properties": {
    "timestamp_ns": {"type": "integer"}, "link_up": {"type": "boolean"}, "safe": {"type": "boolean"},
    "safe_reason": {"type": "string"}, "leak": {"type": "integer"}, "faults": {"type": "integer"},
    "joints_rad": {"type": "array", "items": {"type": "array", "items": {"type": "number"}}},
    "battery_v": {"type": "number"}, "crc_errors": {"type": "integer"}, "bad_frames": {"type": "integer"},
    "status_replies": {"type": "integer"}, "commands_sent": {"type": "integer"},
    "last_command_seq": {"type": "integer"}, "last_command_capture_ns": {"type": "integer"},
    "last_command_write_ns": {"type": "integer"}
  }
}"#;

/// `pipetrack.Heartbeat`.
pub const HEARTBEAT: &str = r#"{
  "title": "pipetrack.Heartbeat",
  "description": "A stage's liveness and counters",
  "type": "object",
  "properties": {
    "stage": {"type": "string"}, "state": {"type": "string"}, "pid": {"type": "integer"},
    "seq": {"type": "integer"}, "timestamp_ns": {"type": "integer"}, "started_ns": {"type": "integer"},
    "received": {"type": "integer"}, "published": {"type": "integer"},
    "skipped": {"type": "array", "items": {"type": "integer"}}, "reconnects": {"type": "integer"},
    "rate_hz": {"type": "number"}, "last_seq": {"type": "integer"}
  }
}"#;

/// `pipetrack.SimTruth`.
pub const SIM_TRUTH: &str = r#"{
  "title": "pipetrack.SimTruth",
  "description": "The simulator's geometric truth for one frame",
  "type": "object",
  "properties": {
    "seq": {"type": "integer"}, "timestamp_ns": {"type": "integer"}, "sim_time_s": {"type": "number"},
    "robot_x_m": {"type": "number"}, "robot_y_m": {"type": "number"}, "robot_heading_deg": {"type": "number"},
    "cross_track_m": {"type": "number"}, "ideal_heading_deg": {"type": "number"},
    "angle_deg": {"type": "number"}, "offset_px": {"type": "number"}, "visible": {"type": "boolean"}
  }
}"#;

#[cfg(test)]
mod tests {
    #[test]
    fn every_schema_is_json_with_a_title() {
        for s in [
            super::COMPRESSED_IMAGE,
            super::RAW_IMAGE,
            super::IMAGE_ANNOTATIONS,
            super::DETECTION,
            super::TRACK_STATE,
            super::MOTION_COMMAND,
            super::LEG_STATUS,
            super::HEARTBEAT,
            super::SIM_TRUTH,
        ] {
            let v: serde_json::Value = serde_json::from_str(s).unwrap_or_else(|e| panic!("{e}: {s}"));
            assert!(v["title"].as_str().is_some_and(|t| t.contains('.')), "{s}");
            assert_eq!(v["type"], "object");
        }
    }
}
