//! Reading recordings back: the messages of an MCAP file in file order
//! (streamed, so a long dive is never loaded whole), the recorded frames as
//! [`FrameBuf`]s, and the recorded detections as [`Detection`]s.
//!
//! Rules:
//! - Messages come in the order they were written (the recorder writes each
//!   channel in capture-time order). Schema and channel records are taken as
//!   they come; a message on an unknown channel is an error.
//! - A file that ends early (a recorder killed between chunk flushes) yields
//!   every complete message, then one error naming the byte offset where
//!   it ends; the iterator stops after it.
//! - Images: `foxglove.CompressedImage` (JPEG or PNG, decoded to RGB8 or
//!   GRAY8) and `foxglove.RawImage` (`rgb8`, `bgr8`, `mono8`, rows of
//!   `step` bytes, kept exactly). The frame's timestamp is the message's
//!   log time (the capture time) and its sequence number the index of the
//!   image in the file.

use std::collections::HashMap;
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use base64::Engine as _;
use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader};
use pipetrack_common::{Detection, FrameBuf, PixelFormat, SearchHint, Segment};
use serde_json::Value;

/// The attachment holding the recorded system's configuration (TOML).
pub const CONFIG_ATTACHMENT: &str = "config.toml";

/// The recorder's channel for frames.
pub const IMAGE_TOPIC: &str = "/camera/image";
/// The recorder's channel for detections.
pub const DETECTION_TOPIC: &str = "/pipetrack/detection";
/// The recorder's channel for track states.
pub const TRACK_TOPIC: &str = "/pipetrack/track";

/// One message of a recording.
#[derive(Clone, Debug)]
pub struct Message {
    /// Its channel's topic, e.g. `/camera/image`.
    pub topic: String,
    /// Its channel's schema name, e.g. `foxglove.RawImage`.
    pub schema: String,
    /// Log time, ns (the capture time for everything that belongs to a frame).
    pub log_time: u64,
    /// Publish time, ns: when the recorder received it (`CLOCK_MONOTONIC`).
    pub publish_time: u64,
    /// The message (JSON for every channel pipetrack writes).
    pub data: Vec<u8>,
}

/// The messages of an MCAP file, streamed in file order.
pub struct Messages {
    path: PathBuf,
    file: File,
    reader: LinearReader,
    schemas: HashMap<u16, String>,
    channels: HashMap<u16, (String, String)>,
    read_bytes: u64,
    done: bool,
    config: Option<String>,
}

impl Messages {
    /// Opens `path`. Errors: the file cannot be opened.
    pub fn open(path: &Path) -> Result<Messages, String> {
        let file = File::open(path).map_err(|e| format!("cannot open {}: {e}", path.display()))?;
        Ok(Messages {
            path: path.to_path_buf(),
            file,
            reader: LinearReader::new(),
            schemas: HashMap::new(),
            channels: HashMap::new(),
            read_bytes: 0,
            done: false,
            config: None,
        })
    }

    /// The [`CONFIG_ATTACHMENT`] once the reader has passed it (the recorder
    /// writes it before the first message).
    pub fn config(&self) -> Option<&str> {
        self.config.as_deref()
    }

    fn fail(&mut self, what: String) -> Option<Result<Message, String>> {
        self.done = true;
        Some(Err(format!("{}: {what}", self.path.display())))
    }
}

impl Iterator for Messages {
    type Item = Result<Message, String>;

    fn next(&mut self) -> Option<Self::Item> {
        while !self.done {
            let record = match self.reader.next_event() {
                None => {
                    self.done = true;
                    return None;
                }
                Some(Err(e)) => {
                    let at = self.read_bytes;
                    return self.fail(format!(
                        "unreadable from about byte {at} ({e}); every message before it was read \
                         (a recorder killed mid-run leaves such a file: `mcap recover` rewrites it)"
                    ));
                }
                Some(Ok(LinearReadEvent::ReadRequest(n))) => {
                    let buf = self.reader.insert(n);
                    match self.file.read(buf) {
                        Ok(got) => {
                            self.read_bytes += got as u64;
                            self.reader.notify_read(got);
                        }
                        Err(e) => return self.fail(format!("cannot read: {e}")),
                    }
                    continue;
                }
                Some(Ok(LinearReadEvent::Record { data, opcode })) => match mcap::parse_record(opcode, data) {
                    Ok(r) => r.into_owned(),
                    Err(e) => {
                        let at = self.read_bytes;
                        return self.fail(format!("bad record near byte {at}: {e}"));
                    }
                },
            };
            match record {
                Record::Schema { header, .. } => {
                    self.schemas.insert(header.id, header.name);
                }
                Record::Channel(c) => {
                    let schema = self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                    self.channels.insert(c.id, (c.topic, schema));
                }
                Record::Attachment { header, data, .. } if header.name == CONFIG_ATTACHMENT => {
                    self.config = Some(String::from_utf8_lossy(&data).into_owned());
                }
                Record::Message { header, data } => {
                    let Some((topic, schema)) = self.channels.get(&header.channel_id).cloned() else {
                        return self.fail(format!("a message on unknown channel {}", header.channel_id));
                    };
                    return Some(Ok(Message {
                        topic,
                        schema,
                        log_time: header.log_time,
                        publish_time: header.publish_time,
                        data: data.into_owned(),
                    }));
                }
                _ => {}
            }
        }
        None
    }
}

/// The configuration stored in the recording at `path` (see
/// [`CONFIG_ATTACHMENT`]), if any.
pub fn config_text(path: &Path) -> Result<Option<String>, String> {
    let mut m = Messages::open(path)?;
    if let Some(Err(e)) = m.next() {
        return Err(e);
    }
    Ok(m.config.take())
}

/// Why [`frames`] gave no frame.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FrameError {
    /// The file cannot be read from here on (it ends early, or a read
    /// failed); the iteration ends after this item.
    Unreadable(String),
    /// This image could not be decoded; the next one follows.
    Image(String),
}

impl std::fmt::Display for FrameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FrameError::Unreadable(e) | FrameError::Image(e) => f.write_str(e),
        }
    }
}

/// The frames of a recording, in file order, each with its capture time
/// (`meta.timestamp_ns`) and its index among the file's images
/// (`meta.seq`). An image that cannot be decoded is a [`FrameError::Image`]
/// naming its index, and the next ones still come; the end of a file cut
/// short is one [`FrameError::Unreadable`].
pub fn frames(path: &Path) -> Result<impl Iterator<Item = Result<FrameBuf, FrameError>>, String> {
    let mut index = 0u64;
    Ok(Messages::open(path)?.filter_map(move |m| match m {
        Err(e) => Some(Err(FrameError::Unreadable(e))),
        Ok(m) if m.topic == IMAGE_TOPIC => {
            let k = index;
            index += 1;
            Some(
                decode_image(&m)
                    .map_err(|e| FrameError::Image(format!("image {k}: {e}")))
                    .map(|mut f| {
                        f.meta.seq = k;
                        f
                    }),
            )
        }
        Ok(_) => None,
    }))
}

/// The frame in an image message (see the module doc for the formats).
pub fn decode_image(m: &Message) -> Result<FrameBuf, String> {
    let v: Value = serde_json::from_slice(&m.data).map_err(|e| format!("not JSON: {e}"))?;
    let data = v["data"].as_str().ok_or("no data")?;
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(data)
        .map_err(|e| format!("data is not base64: {e}"))?;
    let mut frame = match m.schema.as_str() {
        "foxglove.RawImage" => {
            let num = |k: &str| v[k].as_u64().ok_or_else(|| format!("no {k}"));
            let (w, h, step) = (num("width")? as u32, num("height")? as u32, num("step")? as usize);
            let format = match v["encoding"].as_str() {
                Some("rgb8") => PixelFormat::Rgb8,
                Some("bgr8") => PixelFormat::Bgr8,
                Some("mono8") => PixelFormat::Gray8,
                other => return Err(format!("unsupported raw encoding {other:?}")),
            };
            let row = w as usize * format.bytes_per_pixel();
            if step < row || bytes.len() < step * h as usize {
                return Err(format!("{} bytes for {w}×{h} at step {step}", bytes.len()));
            }
            let pixels: Vec<u8> = bytes
                .chunks(step)
                .take(h as usize)
                .flat_map(|r| &r[..row])
                .copied()
                .collect();
            FrameBuf::from_vec(w, h, format, pixels).map_err(|e| e.to_string())?
        }
        "foxglove.CompressedImage" => {
            let img = image::load_from_memory(&bytes).map_err(|e| format!("cannot decode: {e}"))?;
            let (w, h) = (img.width(), img.height());
            if img.color().has_color() {
                FrameBuf::from_vec(w, h, PixelFormat::Rgb8, img.into_rgb8().into_raw())
            } else {
                FrameBuf::from_vec(w, h, PixelFormat::Gray8, img.into_luma8().into_raw())
            }
            .map_err(|e| e.to_string())?
        }
        other => return Err(format!("not an image schema: {other:?}")),
    };
    frame.meta.timestamp_ns = m.log_time;
    Ok(frame)
}

/// A recorded `pipetrack.Detection` (as [`crate::detection_json`] writes
/// it) back as a [`Detection`]: every field, the timings included; a
/// recording made before the hint was recorded reads as "no hint". A
/// measurement written as `null` (JSON has no NaN: the offset of a
/// horizontal pipe, which never meets the middle row) reads back as NaN; a
/// missing field is an error.
pub fn detection_from_json(v: &Value) -> Result<Detection, String> {
    let f = |k: &str| match v.get(k) {
        Some(Value::Null) => Ok(f32::NAN),
        x => x
            .and_then(Value::as_f64)
            .map(|x| x as f32)
            .ok_or_else(|| format!("no {k}")),
    };
    let u = |k: &str| v[k].as_u64().ok_or_else(|| format!("no {k}"));
    let edges = v["edges"].as_array().ok_or("no edges")?;
    let mut segs = [Segment::default(); 2];
    for (s, e) in segs.iter_mut().zip(edges) {
        let c: Vec<f32> = e
            .as_array()
            .ok_or("bad edge")?
            .iter()
            .filter_map(|x| x.as_f64())
            .map(|x| x as f32)
            .collect();
        if c.len() != 4 {
            return Err("bad edge".into());
        }
        *s = Segment {
            x1: c[0],
            y1: c[1],
            x2: c[2],
            y2: c[3],
        };
    }
    let mut d = Detection {
        seq: u("seq")?,
        timestamp_ns: u("timestamp_ns")?,
        width: u("width")? as u32,
        height: u("height")? as u32,
        found: v["found"].as_bool().ok_or("no found")?,
        edges: segs,
        angle_deg: f("angle_deg")?,
        offset_px: f("offset_px")?,
        width_px: f("width_px")?,
        confidence: f("confidence")?,
        ..Default::default()
    };
    for s in pipetrack_common::Stage::ALL {
        if let Some(t) = v["timings_us"][s.name()].as_f64() {
            d.timings.us[s as usize] = t as f32;
        }
    }
    let h = &v["hint"];
    if h.is_object() {
        let hf = |k: &str| h[k].as_f64().map(|x| x as f32).ok_or_else(|| format!("no hint.{k}"));
        d.hint = SearchHint {
            valid: h["valid"].as_bool().ok_or("no hint.valid")?,
            angle_deg: hf("angle_deg")?,
            offset_px: hf("offset_px")?,
            width_px: hf("width_px")?,
            angle_tol_deg: hf("angle_tol_deg")?,
            offset_tol_px: hf("offset_tol_px")?,
        };
    }
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{detection_json, image_message, schemas, RawFrame};
    use std::collections::BTreeMap;

    fn temp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("pipetrack-read-{}-{name}", std::process::id()))
    }

    /// Writes `n` raw frames and `n` JPEG frames (two channels) to `path`.
    fn write_file(path: &Path, n: u64) -> Vec<FrameBuf> {
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(64 << 10))
            .create(std::io::BufWriter::new(File::create(path).unwrap()))
            .unwrap();
        let raw_schema = w
            .add_schema("foxglove.RawImage", "jsonschema", schemas::RAW_IMAGE.as_bytes())
            .unwrap();
        let raw = w
            .add_channel(raw_schema, IMAGE_TOPIC, "json", &BTreeMap::new())
            .unwrap();
        let jpeg_schema = w
            .add_schema(
                "foxglove.CompressedImage",
                "jsonschema",
                schemas::COMPRESSED_IMAGE.as_bytes(),
            )
            .unwrap();
        let jpeg = w
            .add_channel(jpeg_schema, "/other/jpeg", "json", &BTreeMap::new())
            .unwrap();
        let mut frames = Vec::new();
        for k in 0..n {
            let (wd, ht) = (17u32, 9u32);
            // Blue-heavy (B = 200, R ≈ 20 + k) with a little texture, so a
            // channel swap would show.
            let pixels: Vec<u8> = (0..wd * ht)
                .flat_map(|i| [200, 100 + (i % 8) as u8, 20 + k as u8])
                .collect();
            let f = RawFrame {
                seq: k,
                timestamp_ns: 1_000 + k * 33_000_000,
                width: wd,
                height: ht,
                format: PixelFormat::Bgr8,
                pixels: pixels.clone(),
            };
            for (ch, is_raw) in [(raw, true), (jpeg, false)] {
                let header = mcap::records::MessageHeader {
                    channel_id: ch,
                    sequence: k as u32,
                    log_time: f.timestamp_ns,
                    publish_time: f.timestamp_ns,
                };
                w.write_to_known_channel(&header, &image_message(&f, 90, is_raw).unwrap())
                    .unwrap();
            }
            let mut want = FrameBuf::from_vec(wd, ht, PixelFormat::Bgr8, pixels).unwrap();
            want.meta.seq = k;
            want.meta.timestamp_ns = f.timestamp_ns;
            frames.push(want);
        }
        w.finish().unwrap();
        frames
    }

    #[test]
    fn raw_frames_come_back_exactly_and_jpeg_frames_decode() {
        let path = temp("frames.mcap");
        let want = write_file(&path, 5);
        let got: Vec<FrameBuf> = frames(&path).unwrap().map(Result::unwrap).collect();
        assert_eq!(got.len(), 5);
        for (g, w) in got.iter().zip(&want) {
            assert_eq!(g.meta, w.meta);
            assert_eq!(g.data, w.data);
        }
        let jpegs: Vec<_> = Messages::open(&path)
            .unwrap()
            .map(Result::unwrap)
            .filter(|m| m.topic == "/other/jpeg")
            .map(|m| decode_image(&m).unwrap())
            .collect();
        assert_eq!(jpegs.len(), 5);
        assert_eq!((jpegs[0].meta.width, jpegs[0].meta.format), (17, PixelFormat::Rgb8));
        // BGR went in, RGB comes out: same colours (within JPEG's error).
        let (bgr, rgb) = (&want[2].data, &jpegs[2].data);
        let err = bgr
            .chunks_exact(3)
            .zip(rgb.chunks_exact(3))
            .map(|(b, r)| (b[2] as i32 - r[0] as i32).abs() + (b[0] as i32 - r[2] as i32).abs())
            .sum::<i32>() as f64
            / (2 * bgr.len() / 3) as f64;
        assert!(err < 20.0, "mean error {err} (a swap would give about 180)");
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn a_cut_file_gives_its_complete_messages_then_one_error() {
        let path = temp("cut.mcap");
        write_file(&path, 200);
        let bytes = std::fs::read(&path).unwrap();
        let cut = temp("cut-half.mcap");
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let items: Vec<_> = Messages::open(&cut).unwrap().collect();
        let (ok, err): (Vec<_>, Vec<_>) = items.iter().partition(|r| r.is_ok());
        assert!(ok.len() > 20 && ok.len() < 400, "{} messages before the cut", ok.len());
        assert_eq!(err.len(), 1, "one error, then the end");
        assert!(items.last().unwrap().is_err());
        assert!(format!("{:?}", err[0]).contains("mcap recover"), "{:?}", err[0]);
        let _ = std::fs::remove_file(&path);
        let _ = std::fs::remove_file(&cut);
    }

    #[test]
    fn the_stored_configuration_is_found() {
        let path = temp("config.mcap");
        let mut w = mcap::WriteOptions::new()
            .create(std::io::BufWriter::new(File::create(&path).unwrap()))
            .unwrap();
        w.attach(&mcap::Attachment {
            log_time: 1,
            create_time: 1,
            name: CONFIG_ATTACHMENT.into(),
            media_type: "application/toml".into(),
            data: std::borrow::Cow::Borrowed(b"[vision]\nmethod = \"paper\"\n"),
        })
        .unwrap();
        w.finish().unwrap();
        assert_eq!(
            config_text(&path).unwrap().as_deref(),
            Some("[vision]\nmethod = \"paper\"\n")
        );
        let plain = temp("plain.mcap");
        write_file(&plain, 1);
        assert_eq!(config_text(&plain).unwrap(), None);
        let _ = std::fs::remove_file(&path);
        let _ = std::fs::remove_file(&plain);
    }

    #[test]
    fn detections_round_trip_through_their_json() {
        let mut d = Detection {
            seq: 42,
            timestamp_ns: 123_456_789_012,
            width: 640,
            height: 480,
            found: true,
            angle_deg: -12.345_678,
            offset_px: 33.3,
            width_px: 61.07,
            confidence: 0.8123,
            hint: SearchHint {
                valid: true,
                angle_deg: 1.5,
                offset_px: -7.25,
                width_px: 60.1,
                angle_tol_deg: 10.0,
                offset_tol_px: 48.3,
            },
            ..Default::default()
        };
        d.edges[0] = Segment {
            x1: 1.1,
            y1: 2.2,
            x2: 3.3,
            y2: 479.9,
        };
        d.timings.us[3] = 17.25;
        let back = detection_from_json(&serde_json::from_str(&detection_json(&d).to_string()).unwrap()).unwrap();
        assert_eq!(back, d);
        // A horizontal pipe: no offset (NaN, written as null) comes back as NaN.
        d.angle_deg = 90.0;
        d.offset_px = f32::NAN;
        let text = detection_json(&d).to_string();
        assert!(text.contains("\"offset_px\":null"), "{text}");
        let back = detection_from_json(&serde_json::from_str(&text).unwrap()).unwrap();
        assert!(back.offset_px.is_nan() && back.angle_deg == 90.0, "{back:?}");
        // A field left out is still an error.
        let mut v: Value = serde_json::from_str(&text).unwrap();
        v.as_object_mut().unwrap().remove("width_px");
        assert_eq!(detection_from_json(&v).unwrap_err(), "no width_px");
    }
}
