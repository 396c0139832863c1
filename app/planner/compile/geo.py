"""Local metric frames and their link to WGS84 (plan in metres, convert only for GeoJSON)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import numpy.typing as npt
from pyproj import CRS, Transformer


@dataclass(frozen=True)
class LocalFrame:
    """Azimuthal-equidistant projection centred at (lon0, lat0), shifted by (x0_m, y0_m).

    local (x, y) = projected (X, Y) - (x0_m, y0_m). For a rectangle area with an ``origin`` the
    projection centre is that south-west corner and the shift is zero; for a polygon area the
    centre is the polygon's centroid and the shift puts its bounding box's south-west corner at 0.
    """

    lon0: float
    lat0: float
    x0_m: float = 0.0
    y0_m: float = 0.0

    @cached_property
    def _crs(self) -> CRS:
        return CRS.from_proj4(
            f"+proj=aeqd +lat_0={self.lat0} +lon_0={self.lon0} +x_0=0 +y_0=0 +datum=WGS84 +units=m"
        )

    @cached_property
    def _forward(self) -> Transformer:
        return Transformer.from_crs(CRS.from_epsg(4326), self._crs, always_xy=True)

    @cached_property
    def _inverse(self) -> Transformer:
        return Transformer.from_crs(self._crs, CRS.from_epsg(4326), always_xy=True)

    def to_local(self, lon: float, lat: float) -> tuple[float, float]:
        x, y = self._forward.transform(lon, lat)
        return float(x) - self.x0_m, float(y) - self.y0_m

    def to_local_array(self, lonlat: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Vectorised :meth:`to_local` for an (n, 2) array of lon/lat rows."""
        x, y = self._forward.transform(lonlat[:, 0], lonlat[:, 1])
        return np.column_stack([np.asarray(x) - self.x0_m, np.asarray(y) - self.y0_m])

    def to_lonlat(self, x_m: float, y_m: float) -> tuple[float, float]:
        lon, lat = self._inverse.transform(x_m + self.x0_m, y_m + self.y0_m)
        return float(lon), float(lat)

    def to_lonlat_array(self, xy: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Vectorised :meth:`to_lonlat` for an (n, 2) array of local x/y rows."""
        lon, lat = self._inverse.transform(xy[:, 0] + self.x0_m, xy[:, 1] + self.y0_m)
        return np.column_stack([np.asarray(lon), np.asarray(lat)])

    def shifted(self, x0_m: float, y0_m: float) -> LocalFrame:
        return LocalFrame(self.lon0, self.lat0, self.x0_m + x0_m, self.y0_m + y0_m)
