//! Flights as animated GIFs: a flight's samples (time, position, attitude) resampled at a frame
//! rate in flight time, each frame drawn by [`render::draw`] with the path flown up to it,
//! quantised to its own 256 colours and written with the `gif` crate. `sil --demo` and
//! `policy eval --gif` write one; Gymnasium's `RecordVideo` uses the same frames.
//!
//! Frames are drawn and quantised on all cores (each is independent) and written in order, so a
//! 20 s flight at 10 frames per second costs about a second.

use crate::render::{self, Scene};
use crate::PlotError;
use nalgebra::{UnitQuaternion, Vector3};
use rayon::prelude::*;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// One moment of a flight.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Flight time [s].
    pub t: f64,
    pub pos: Vector3<f64>,
    pub att: UnitQuaternion<f64>,
}

/// What the animation shows besides the vehicle.
#[derive(Clone, Debug)]
pub struct Film<'a> {
    /// The flight, in time order.
    pub samples: &'a [Sample],
    pub goal: Vector3<f64>,
    /// The wind force [N, world frame] (an arrow).
    pub wind: Vector3<f64>,
    /// The fence's radius and ceiling [m], when there is one.
    pub fence: Option<(f64, f64)>,
}

/// How the animation is encoded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    pub width: u16,
    pub height: u16,
    /// Frames per second of playback.
    pub fps: f64,
    /// Flight seconds per second of playback (1 = real time).
    pub speed: f64,
    /// How long the last frame stays before the loop starts again [s].
    pub hold_last_s: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            width: 480,
            height: 360,
            fps: 10.0,
            speed: 1.0,
            hold_last_s: 1.5,
        }
    }
}

/// Trail points kept at least this far apart [m] (as the Python package's render).
const TRAIL_STEP_M: f64 = 0.01;
/// NeuQuant's sampling factor, 1 (best) to 30 (fastest): the frames are flat colours and soft
/// edges, which 10 keeps without visible banding at a third of the cost of 1.
const QUANTISE_SPEED: i32 = 10;

/// The sample each frame shows: frames every `speed / fps` seconds of flight time from the first
/// sample to the last, each showing the last sample at or before its time; the last sample always
/// closes the film. Empty when there are no samples.
pub fn frame_samples(times: &[f64], fps: f64, speed: f64) -> Vec<usize> {
    let (Some(&t0), Some(&t1)) = (times.first(), times.last()) else {
        return Vec::new();
    };
    let step = speed / fps;
    let mut frames = Vec::new();
    let mut i = 0;
    let mut k = 0u64;
    loop {
        let t = t0 + k as f64 * step;
        if t > t1 {
            break;
        }
        while i + 1 < times.len() && times[i + 1] <= t {
            i += 1;
        }
        frames.push(i);
        k += 1;
    }
    if frames.last() != Some(&(times.len() - 1)) {
        frames.push(times.len() - 1);
    }
    frames
}

/// Write `film` to `path` as a looping animated GIF; returns the number of frames.
pub fn write_gif(path: &Path, film: &Film, set: &Settings) -> Result<usize, PlotError> {
    let bad = |why: String| {
        Err(PlotError(format!(
            "cannot animate {}: {why}",
            path.display()
        )))
    };
    if film.samples.is_empty() {
        return bad("the flight has no samples".into());
    }
    if !(set.fps > 0.0 && set.fps <= 100.0 && set.speed > 0.0 && set.speed.is_finite()) {
        return bad(format!(
            "{} frames/s at {}× flight time: give 0 < fps ≤ 100 and a positive speed",
            set.fps, set.speed
        ));
    }
    if set.width < 16 || set.height < 16 {
        return bad(format!(
            "a frame of {} × {} pixels: each side at least 16",
            set.width, set.height
        ));
    }
    crate::ensure_dir(path)?;
    // The trail as each sample saw it: its length in the one trail of the whole flight.
    let mut trail = Vec::new();
    let trail_len: Vec<usize> = film
        .samples
        .iter()
        .map(|s| {
            render::extend_trail(&mut trail, s.pos, TRAIL_STEP_M);
            trail.len()
        })
        .collect();
    let times: Vec<f64> = film.samples.iter().map(|s| s.t).collect();
    let picks = frame_samples(&times, set.fps, set.speed);
    let (w, h) = (set.width, set.height);
    let delay_cs = (100.0 / set.fps).round().max(1.0) as u16;
    let last = picks.len() - 1;
    let frames: Vec<gif::Frame<'static>> = picks
        .par_iter()
        .enumerate()
        .map(|(k, &i)| {
            let s = &film.samples[i];
            let scene = Scene {
                pos: s.pos,
                att: s.att,
                goal: film.goal,
                trail: &trail[..trail_len[i]],
                wind: film.wind,
                fence: film.fence,
            };
            let rgb = render::draw(&scene, w as usize, h as usize);
            let mut f = gif::Frame::from_rgb_speed(w, h, &rgb, QUANTISE_SPEED);
            f.delay = if k == last {
                delay_cs.max((set.hold_last_s * 100.0).round() as u16)
            } else {
                delay_cs
            };
            f
        })
        .collect();
    let file = File::create(path)
        .map_err(|e| PlotError(format!("cannot create {}: {e}", path.display())))?;
    let io = |e: gif::EncodingError| PlotError(format!("cannot write {}: {e}", path.display()));
    let mut enc = gif::Encoder::new(BufWriter::new(file), w, h, &[]).map_err(io)?;
    enc.set_repeat(gif::Repeat::Infinite).map_err(io)?;
    for f in &frames {
        enc.write_frame(f).map_err(io)?;
    }
    enc.into_inner()
        .map_err(|e| PlotError(format!("cannot write {}: {e}", path.display())))?;
    Ok(frames.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_step_through_flight_time_and_end_on_the_last_sample() {
        let times: Vec<f64> = (0..=100).map(|i| i as f64 * 0.01).collect(); // 1 s at 100 Hz
        let f = frame_samples(&times, 10.0, 1.0);
        assert_eq!(f.len(), 11);
        assert_eq!(f[..3], [0, 10, 20]);
        assert_eq!(*f.last().unwrap(), 100);
        // Twice the flight speed: half the frames.
        assert_eq!(frame_samples(&times, 10.0, 2.0).len(), 6);
        // Uneven samples: each frame shows the last one at or before its time.
        assert_eq!(
            frame_samples(&[0.0, 0.05, 0.31], 10.0, 1.0),
            [0, 1, 1, 1, 2]
        );
        assert!(frame_samples(&[], 10.0, 1.0).is_empty());
        assert_eq!(frame_samples(&[3.0], 10.0, 1.0), [0]);
    }

    fn flight() -> Vec<Sample> {
        (0..=200)
            .map(|i| {
                let t = i as f64 * 0.01;
                Sample {
                    t,
                    pos: Vector3::new(2.0 - t, 0.0, 0.5 * t),
                    att: UnitQuaternion::from_euler_angles(0.0, -0.3 * (1.0 - t), 0.0),
                }
            })
            .collect()
    }

    #[test]
    fn a_flight_becomes_a_looping_gif_whose_frames_show_it_moving() {
        let dir = std::env::temp_dir().join(format!("marq-gif-{}", std::process::id()));
        let path = dir.join("flight.gif");
        let samples = flight();
        let film = Film {
            samples: &samples,
            goal: Vector3::new(0.0, 0.0, 1.0),
            wind: Vector3::new(0.075, 0.075, 0.075),
            fence: Some((5.0, 3.0)),
        };
        let set = Settings {
            width: 96,
            height: 64,
            ..Settings::default()
        };
        let n = write_gif(&path, &film, &set).unwrap();
        assert_eq!(n, 21);
        let mut opts = gif::DecodeOptions::new();
        opts.set_color_output(gif::ColorOutput::RGBA);
        let mut dec = opts.read_info(File::open(&path).unwrap()).unwrap();
        assert_eq!((dec.width(), dec.height()), (96, 64));
        let mut frames = Vec::new();
        while let Some(f) = dec.read_next_frame().unwrap() {
            frames.push((f.delay, f.buffer.to_vec()));
        }
        assert_eq!(frames.len(), n);
        assert_eq!(frames[0].0, 10);
        assert_eq!(frames[n - 1].0, 150, "the last frame holds");
        let differing = frames[0]
            .1
            .iter()
            .zip(&frames[n - 1].1)
            .filter(|(a, b)| a != b)
            .count();
        assert!(differing > 100, "first and last frames alike: {differing}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn what_cannot_be_animated_is_refused_with_the_reason() {
        let path = std::env::temp_dir().join("marq-gif-refused.gif");
        let samples = flight();
        let film = Film {
            samples: &samples,
            goal: Vector3::zeros(),
            wind: Vector3::zeros(),
            fence: None,
        };
        let e = write_gif(
            &path,
            &Film {
                samples: &[],
                ..film.clone()
            },
            &Settings::default(),
        )
        .unwrap_err();
        assert!(e.0.contains("no samples"), "{e}");
        let e = write_gif(
            &path,
            &film,
            &Settings {
                fps: 0.0,
                ..Settings::default()
            },
        )
        .unwrap_err();
        assert!(e.0.contains("fps"), "{e}");
        assert!(!path.exists());
    }
}
