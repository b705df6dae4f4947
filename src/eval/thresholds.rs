//! The threshold grids, built with the same floating-point operations as the
//! reference implementations so that comparisons against them flip at the
//! same values.

/// `numpy.linspace(start, stop, num)`: `i * step + start`, the last element
/// set to `stop` exactly.
pub fn np_linspace(start: f64, stop: f64, num: usize) -> Vec<f64> {
    match num {
        0 => Vec::new(),
        1 => vec![start],
        _ => {
            let step = (stop - start) / (num - 1) as f64;
            let mut v: Vec<f64> = (0..num).map(|i| i as f64 * step + start).collect();
            v[num - 1] = stop;
            v
        }
    }
}

/// pycocotools' `iouThrs`: `np.linspace(.5, 0.95, round((0.95 - .5) / .05) + 1)`.
pub fn coco_iou_thresholds() -> Vec<f64> {
    let num = ((0.95_f64 - 0.5) / 0.05).round() as usize + 1;
    np_linspace(0.5, 0.95, num)
}

/// pycocotools' `recThrs`: `np.linspace(.0, 1.00, round((1.00 - .0) / .01) + 1)`.
pub fn coco_recall_thresholds() -> Vec<f64> {
    let num = ((1.00_f64 - 0.0) / 0.01).round() as usize + 1;
    np_linspace(0.0, 1.0, num)
}

/// The YOLO validators' `iouv = torch.linspace(0.5, 0.95, 10)`: a float32
/// tensor, so the thresholds are the float32 values nearest to 0.50, 0.55, …,
/// 0.95 (what torch's CPU linspace yields), compared against float32 IoUs.
pub fn yolo_iou_thresholds() -> [f32; 10] {
    [0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coco_grid_has_numpy_rounding() {
        let iou = coco_iou_thresholds();
        assert_eq!(iou.len(), 10);
        // numpy's linspace gives 0.8999999999999999, not 0.9.
        assert_eq!(iou[8], 0.8999999999999999);
        assert_eq!(iou[9], 0.95);
        let rec = coco_recall_thresholds();
        assert_eq!(rec.len(), 101);
        assert_eq!(rec[100], 1.0);
        assert_eq!(rec[7], 7.0 * 0.01);
    }

    #[test]
    fn yolo_grid_is_float32() {
        let t = yolo_iou_thresholds();
        assert_eq!(t[1] as f64, 0.550000011920929);
        assert_eq!(t[6] as f64, 0.800000011920929);
    }
}
