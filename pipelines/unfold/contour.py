"""Simplified garment contour (thesis 4.3): the largest blob of the mask, simplified with
Ramer-Douglas-Peucker (OpenCV's ``approxPolyDP``) at epsilon = 1% of its perimeter."""

from __future__ import annotations

import cv2
import numpy as np

RDP_EPSILON = 0.010  # x perimeter (the authors' code)


def largest_blob(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool: the largest 8-connected component of ``mask``."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if n <= 1:
        return np.zeros(mask.shape, bool)
    return labels == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))


def garment_contour(mask: np.ndarray, epsilon: float = RDP_EPSILON) -> np.ndarray:
    """(K, 2) float polygon of (row, col) pixel vertices, closed implicitly (edge k joins
    vertex k and k + 1 mod K), of the largest blob of ``mask``; K >= 3, or 0 rows when the
    mask is empty."""
    blob = largest_blob(mask).astype(np.uint8)
    contours, _ = cv2.findContours(blob, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return np.zeros((0, 2))
    c = max(contours, key=cv2.contourArea)
    poly = cv2.approxPolyDP(c, epsilon * cv2.arcLength(c, True), True)[:, 0, :]
    if len(poly) < 3:
        return np.zeros((0, 2))
    return poly[:, ::-1].astype(np.float64)  # OpenCV (x, y) = (col, row)
