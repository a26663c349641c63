//! What a measured pile leaves behind: `report.json`, `report.html`, `points.ply` and
//! `pile.ply` in the workspace.

use std::path::{Path, PathBuf};

use markerless_imu::{MetricScale, TimedPose};
use markerless_sfm::workspace::temporary;
use markerless_volume::{
    write_points_ply, write_report_html, write_surface_ply, Plot, Series, Views, VolumeEstimate, VolumeReport,
};
use serde::Serialize;

use crate::{RulerReport, ScaleReport, StockpileError};

/// Wall time per stage, seconds.
#[derive(Clone, Debug, Serialize)]
pub struct Timings {
    /// Tracking (decoding included).
    pub track: f64,
    /// Mapping.
    pub sfm: f64,
    /// Metric scale (IMU and/or ruler).
    pub scale: f64,
    /// Ground, pile, dense surface and volume.
    pub volume: f64,
}

/// `report.json`: the volume with its interval, the scale and what the run saw.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// Volume, interval, areas, heights, warnings.
    #[serde(flatten)]
    pub volume: VolumeReport,
    /// The metric scale and its source.
    pub scale: ScaleReport,
    /// `t_imu = t_video + offset`, s (with an IMU log).
    pub imu_time_offset_s: Option<f64>,
    /// The ruler's measurement, when a ruler length was given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ruler: Option<RulerReport>,
    /// Keyframes tracked.
    pub keyframes: usize,
    /// Keyframes in the model.
    pub registered_keyframes: usize,
    /// Reprojection RMSE of the model, pixels.
    pub reprojection_rmse_px: f64,
    /// Wall time per stage.
    pub timings_s: Timings,
}

impl Report {
    /// Net volume, m³.
    pub fn volume_m3(&self) -> f64 {
        self.volume.volume_m3
    }

    /// 95 % interval of the volume, m³.
    pub fn ci95_m3(&self) -> [f64; 2] {
        self.volume.volume_ci95_m3
    }

    /// The summary lines of `report.html` (label, text).
    fn html_lines(&self) -> Vec<(String, String)> {
        let mut lines = vec![("Scale".to_string(), self.scale.human())];
        if let Some(offset) = self.imu_time_offset_s {
            lines.push(("IMU–video offset".to_string(), format!("{offset:.4} s")));
        }
        if let (Some(r), Some(_)) = (&self.ruler, self.imu_time_offset_s) {
            lines.push(("Ruler cross-check".to_string(), r.human()));
        }
        let t = &self.timings_s;
        lines.extend([
            (
                "Keyframes registered".to_string(),
                format!("{} of {}", self.registered_keyframes, self.keyframes),
            ),
            (
                "Time per stage".to_string(),
                format!(
                    "track {:.1} s, reconstruct {:.1} s, scale {:.1} s, volume {:.1} s",
                    t.track, t.sfm, t.scale, t.volume
                ),
            ),
        ]);
        lines
    }
}

/// Writes `report.json`, `report.html` (with `plots`), `points.ply` (dense points) and
/// `pile.ply` (the measured surface) into `dir`; returns the path of `report.html`.
pub fn write_report(
    dir: &Path,
    report: &Report,
    views: &Views,
    estimate: &VolumeEstimate,
    plots: &[Plot],
) -> Result<PathBuf, StockpileError> {
    // Each file is written under a temporary name and renamed into place.
    let settle = |path: PathBuf| {
        std::fs::rename(temporary(&path), &path)
            .map_err(|source| StockpileError::Write { path: path.clone(), source })
    };
    let json = dir.join("report.json");
    let text = serde_json::to_string_pretty(report)
        .map_err(|e| StockpileError::Write { path: json.clone(), source: e.into() })?;
    std::fs::write(temporary(&json), text)
        .map_err(|source| StockpileError::Write { path: json.clone(), source })?;
    let html = dir.join("report.html");
    write_report_html(&temporary(&html), views, estimate, &report.html_lines(), plots)?;
    let (points, pile) = (dir.join("points.ply"), dir.join("pile.ply"));
    write_points_ply(&temporary(&points), &estimate.dense)?;
    write_surface_ply(&temporary(&pile), estimate)?;
    for path in [json, html.clone(), points, pile] {
        settle(path)?;
    }
    Ok(html)
}

/// The IMU scale fit for the report: keyframe speed from the scaled camera path (central
/// differences) against the speed the visual–inertial alignment estimated, over IMU time.
pub fn imu_fit_plot(m: &MetricScale, poses: &[TimedPose]) -> Option<Plot> {
    let a = m.alignment.as_ref()?;
    let used: Vec<(f64, nalgebra::Vector3<f64>)> = a
        .keyframes
        .iter()
        .filter_map(|&k| poses.get(k))
        .map(|p| (p.t + m.time_offset_s, p.cam_from_world.centre() * m.metres_per_unit))
        .collect();
    let visual: Vec<[f64; 2]> = used
        .windows(3)
        .filter(|w| w[2].0 > w[0].0)
        .map(|w| [w[1].0, (w[2].1 - w[0].1).norm() / (w[2].0 - w[0].0)])
        .collect();
    let inertial: Vec<[f64; 2]> = used.iter().zip(&a.velocities).map(|((t, _), v)| [*t, v.norm()]).collect();
    Some(Plot {
        id: "imu-fit".into(),
        title: "Scale fit (IMU)".into(),
        caption: format!(
            "Walking speed from the camera path scaled by {:.5} m/unit (grey) and from the visual–inertial alignment (blue); they agree when the scale fits.",
            m.metres_per_unit
        ),
        x_label: "IMU time (s)".into(),
        y_label: "speed (m/s)".into(),
        series: vec![
            Series { name: "camera path × scale".into(), colour: "#888".into(), points: visual },
            Series { name: "IMU alignment".into(), colour: "#27c".into(), points: inertial },
        ],
    })
}
