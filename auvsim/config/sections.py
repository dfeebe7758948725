"""The configuration sections: typed dataclasses, every knob made with `knob` (unit, range, choices, doc)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any


def knob(
    default: Any,
    *,
    lo: float | None = None,
    hi: float | None = None,
    choices: tuple[Any, ...] | None = None,
    length: int | None = None,
    doc: str = "",
) -> Any:
    """A config field with its accepted range (inclusive) or choices, checked by `validate`.

    For a list knob, `lo`/`hi` bound every element (each must be a finite number) and `length`, when
    given, is the number of elements it must have.
    """
    meta = {"lo": lo, "hi": hi, "choices": choices, "length": length, "doc": doc}
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda d=default: type(d)(d), metadata=meta)
    return field(default=default, metadata=meta)


@dataclass
class RouteConfig:
    """Which cable route to use: a reference path (1-5) or a user route file."""

    path: int = knob(3, lo=1, hi=5, doc="reference path number of Tables I/II")
    file: str = knob("", doc="custom route file (CSV x,y[,z] / lon,lat[,depth] or GeoJSON); overrides path")
    crs: str = knob(
        "",
        doc="custom route: CRS of the file's coordinates (EPSG code, e.g. EPSG:32630 for UTM 30N easting, northing); "
        "'' = the GeoJSON crs member, WGS84 for lon,lat or GeoJSON without one, local metres for x,y",
    )
    burial_intervals_m: list = knob([], doc="custom route: buried [start, end] along-distance pairs in metres")
    depth_m: float = knob(775.0, lo=0.0, hi=11000.0, doc="custom route: water depth at the seafloor")
    initial_uncertainty_m: float = knob(
        0.0, lo=0.0, hi=2000.0, doc="custom route: 3-sigma prior half-width; 0 = 10 % of depth"
    )
    seed: int = knob(0, lo=0, doc="seed of the procedural reference geometry")
    bend_radius_m: float = knob(1.5, lo=0.1, hi=1000.0, doc="minimum bend radius of the cable")
    sample_spacing_m: float = knob(0.1, lo=0.01, hi=1.0, doc="ground-truth polyline spacing along the cable")


@dataclass
class DisplacementConfig:
    """How the prior map is displaced from the truth (paper section III)."""

    level: str = knob("high", choices=("low", "medium", "high"), doc="30 / 60 / 90 % of the initial uncertainty")
    trial: int = knob(0, lo=0, doc="trial index; with the run seed it draws side, rotation and shape")
    rotation_end_offset_frac: float = knob(
        0.05, lo=0.0, hi=1.0, doc="max lateral offset the rotation adds at the route ends, fraction of the uncertainty"
    )
    shape_error_frac: float = knob(
        0.03, lo=0.0, hi=1.0, doc="std of the along-varying lateral offset, fraction of the uncertainty"
    )
    shape_error_max_m: float = knob(1.0, lo=0.0, hi=1000.0, doc="cap on that std in metres")
    shape_wavelength_min_m: float = knob(50.0, lo=1.0, hi=10000.0, doc="shortest wavelength of the shape error")
    shape_wavelength_max_m: float = knob(100.0, lo=1.0, hi=10000.0, doc="longest wavelength of the shape error")
    node_spacing_m: float = knob(1.0, lo=0.05, hi=50.0, doc="prior map point spacing")
    prior_model: str = knob(
        "paper",
        choices=("paper", "as_laid"),
        doc="paper: the displaced truth with a small shape error (it keeps the true meander); as_laid: a smoothed "
        "as-laid record with a correlated lateral error (auvsim/routes/prior.py)",
    )
    as_laid_error_frac: float = knob(
        1.0 / 3.0,
        lo=0.0,
        hi=1.0,
        doc="as_laid: 1-sigma of the correlated lateral error, fraction of the initial uncertainty U "
        "(1/3: U is its 3-sigma, paper Sec. I); its route mean is replaced by the displacement level",
    )
    as_laid_correlation_depths: float = knob(
        1.0,
        lo=0.001,
        hi=1000.0,
        doc="as_laid: correlation length of that error (squared-exponential), in water depths (layback ~ depth)",
    )
    as_laid_smoothing_depths: float = knob(
        1.0,
        lo=0.0,
        hi=1000.0,
        doc="as_laid: the record is the truth smoothed by a Gaussian-weighted local line of this 1-sigma, in water "
        "depths (0: the record keeps the true shape)",
    )
    as_laid_stretch_frac: float = knob(
        0.0,
        lo=0.0,
        hi=0.5,
        doc="as_laid: along-track stretch of the record drawn uniformly in +/- this fraction (0: off)",
    )


@dataclass
class SceneConfig:
    """Seafloor scene: terrain and cable meshes."""

    cable_diameter_m: float = knob(0.025, lo=0.005, hi=0.5, doc="cable outer diameter")
    cable_rgba: list = knob(
        [0.08, 0.08, 0.09, 1.0], lo=0.0, hi=1.0, length=4, doc="cable colour (dark deep-sea cable by default)"
    )
    chunk_length_m: float = knob(10.0, lo=1.0, hi=100.0, doc="cable mesh chunk length (one geom each)")
    transition_length_m: float = knob(1.0, lo=0.0, hi=20.0, doc="partly buried zone at each end of a buried section")
    terrain_margin_m: float = knob(10.0, lo=0.0, hi=500.0, doc="terrain margin beyond the search area")
    seed: int = knob(0, lo=0, doc="terrain and texture seed")
    cable_ring_segments: int = knob(12, lo=3, hi=64, doc="vertices around the cable tube's circular section")
    cable_specular: float = knob(0.3, lo=0.0, hi=1.0, doc="cable material specularity")
    cable_shininess: float = knob(0.3, lo=0.0, hi=1.0, doc="cable material shininess")
    burial_cover_diameters: float = knob(
        1.0, lo=1.0, hi=20.0, doc="sediment over the top of a fully buried cable, in cable diameters"
    )
    transition_wiggle: float = knob(
        0.35, lo=0.0, hi=1.0, doc="amplitude of the intermittent exposure in transition zones (0 = smooth ramp)"
    )
    terrain_halfwidth_uncertainties: float = knob(
        2.0, lo=0.5, hi=10.0, doc="terrain half-width either side of the route, in initial uncertainties (+ margin)"
    )
    terrain_max_triangles: int = knob(
        24000, lo=2, hi=5_000_000, doc="triangle budget of the terrain mesh over terrain_budget_length_m along (fps)"
    )
    terrain_budget_length_m: float = knob(
        330.0,
        lo=1.0,
        hi=1e7,
        doc="along length (m) the terrain triangle budget spans (330: the longest reference route, path 3, spans "
        "323 m): a longer route keeps this grid spacing (render tiles hold the rows near the camera), a shorter "
        "one is gridded finer within the budget",
    )
    terrain_min_spacing_m: float = knob(0.25, lo=0.01, hi=100.0, doc="finest terrain grid spacing")
    terrain_rgb: list = knob([0.42, 0.39, 0.33], lo=0.0, hi=1.0, length=3, doc="sediment base colour")
    texture_size_px: int = knob(
        1024,
        lo=16,
        hi=4096,
        doc="sediment texture tile resolution (1024: 2.3 mm texels, finer than the camera's 2.7 mm pixels at 1.5 m)",
    )
    texture_ripple_periods: int = knob(4, lo=1, hi=64, doc="ripple wavelengths per texture tile")
    texture_grain: float = knob(
        0.5,
        lo=0.0,
        hi=3.0,
        doc="scale of the sediment texture's cm / mm grain contrast (1: 6 % at 2 cm and 8 % at 5 mm; 0.5 chosen by "
        "eye against seabed photographs, not measured; 0: the smooth mottling alone); detector recall depends on it",
    )
    shallow_depth_m: float = knob(200.0, lo=0.0, hi=11000.0, doc="routes shallower than this get downwelling light")
    ambient_rgb: list = knob(
        [0.05, 0.07, 0.08], lo=0.0, hi=1.0, length=3, doc="downwelling ambient light of shallow routes"
    )
    cull_radius_m: float = knob(40.0, lo=1.0, hi=10000.0, doc="Scene.cull: hide cable chunks farther than this")
    tile_length_m: float = knob(
        100.0,
        lo=0.0,
        hi=100000.0,
        doc="missions render from a model of this much route (along the truth frame, m) plus the far clip "
        "distance either side, rebuilt as the vehicle moves on (auvsim.scene.tiles); 0: one model of the whole scene",
    )
    clutter: str = knob(
        "typical",
        choices=("none", "light", "typical", "heavy"),
        doc="seabed clutter preset (densities per site in scene/clutter_presets.py); the clutter_* knobs override it",
    )
    clutter_rock_cover: float = knob(
        -1.0, lo=-1.0, hi=0.5, doc="area fraction covered by rocks of every size (Golombek & Rapp 1997 k); -1 = preset"
    )
    clutter_gravel_cover: float = knob(
        -1.0, lo=-1.0, hi=0.9, doc="area fraction of gravel / shell-hash patches; -1 = preset"
    )
    clutter_biota_cover: float = knob(
        -1.0, lo=-1.0, hi=0.5, doc="area fraction of biota patches (bacterial mats, encrusting fauna); -1 = preset"
    )
    clutter_debris_per_ha: float = knob(
        -1.0, lo=-1.0, hi=200.0, doc="linear debris (rope, chain, old cable, pipe) per hectare; -1 = preset"
    )
    clutter_debris_crossings_per_100m: float = knob(
        -1.0, lo=-1.0, hi=50.0, doc="linear debris laid across or beside the route, per 100 m of route; -1 = preset"
    )
    clutter_scars_per_100m: float = knob(
        -1.0, lo=-1.0, hi=20.0, doc="trawl scars / anchor drag marks crossing the route per 100 m of route; -1 = preset"
    )
    clutter_ripple_cover: float = knob(
        -1.0, lo=-1.0, hi=1.0, doc="area fraction of sand patches with ripple relief as geometry; -1 = preset"
    )
    clutter_triangles_per_m2: float = knob(
        -1.0, lo=-1.0, hi=1e6, doc="budget of clutter triangles per m2 of seabed (rocks, gravel, biota); -1 = preset"
    )
    clutter_rock_min_m: float = knob(
        0.05, lo=0.01, hi=1.0, doc="smallest rock drawn as a mesh (smaller stones are gravel / texture)"
    )
    clutter_cull_margin_m: float = knob(
        1.0, lo=0.0, hi=100.0, doc="Scene.cull_clutter: clutter shown within 1.5 x camera altitude + this margin"
    )
    mound_height_diameters: float = knob(
        1.0, lo=0.0, hi=10.0, doc="sediment mound over burial transitions, height in cable diameters (0: none)"
    )
    mound_width_m: float = knob(0.3, lo=0.02, hi=5.0, doc="full width (4 sigma) of the sediment mound across the cable")
    scour_berm_diameters: float = knob(
        0.6, lo=0.0, hi=10.0, doc="height of the scour berms beside exposed cable near a transition, in diameters"
    )
    scour_length_m: float = knob(1.5, lo=0.0, hi=20.0, doc="length of the scour channel on the exposed side")
    scour_depth_diameters: float = knob(
        0.6,
        lo=0.0,
        hi=5.0,
        doc="depth of the scour pit under the exposed cable before a transition, in cable diameters; "
        "the cable free-spans over it (0: no pit; 0.6: Sumer & Fredsoe 2002, equilibrium scour under a pipe in current)",
    )
    scour_width_m: float = knob(
        0.3, lo=0.02, hi=5.0, doc="full width of the scour pit across the cable (cosine cross-section)"
    )
    relief_halfwidth_m: float = knob(
        2.5,
        lo=0.0,
        hi=50.0,
        doc="sand ripples as geometry within this distance of the cable (camera swath at 4 m altitude: 2.3 m); "
        "0 = ripples in the texture only",
    )
    relief_spacing_m: float = knob(
        0.1, lo=0.02, hi=1.0, doc="largest vertex spacing of the ripple / scour geometry (6 per 0.6 m ripple)"
    )
    relief_tile_m: float = knob(
        4.0, lo=0.5, hi=100.0, doc="ripple / scour geometry is one geom per tile this wide, culled near the camera"
    )
    relief_max_triangles: int = knob(
        4_000_000,
        lo=0,
        hi=50_000_000,
        doc="triangle budget of the ripple / scour geometry one render model (a tile) holds (build fails beyond)",
    )
    cable_fouling: float = knob(
        -1.0, lo=-1.0, hi=1.0, doc="share of the cable surface under biofouling (1 = fully fouled); -1 = preset"
    )
    cable_fouling_rgb: list = knob(
        [0.47, 0.44, 0.33], lo=0.0, hi=1.0, length=3, doc="biofouling colour (hydroids, sponges, sediment film)"
    )
    cable_colour_variation: float = knob(
        0.08, lo=0.0, hi=0.5, doc="relative jacket colour mottling along the cable (wear, sediment film)"
    )


@dataclass
class VehicleConfig:
    """The AUV: model file, navigation sensors and guidance set points."""

    model: str = knob("models/auv.json", doc="vehicle parameter file (its MJCF lies beside it)")
    speed_mps: float = knob(0.25, lo=0.01, hi=3.0, doc="inspection speed through the water")
    altitude_m: float = knob(1.5, lo=0.3, hi=20.0, doc="altitude set point above the seabed")
    # +-3 m/s per component: above the fastest open-ocean currents (western boundary currents such as the
    # Gulf Stream, of order 2 m/s at the surface) and at the vehicle's own speed ceiling; more is a unit error.
    current_enu_mps: list = knob(
        [0.0, 0.0, 0.0], lo=-3.0, hi=3.0, length=3, doc="constant ocean current (east, north, up), m/s each"
    )
    current_variation_mps: float = knob(0.0, lo=0.0, hi=2.0, doc="std of the slow random current variation")
    current_time_constant_s: float = knob(
        600.0, lo=1.0, hi=1e6, doc="correlation time of the current variation (first-order Gauss-Markov)"
    )
    nav_drift_frac: float = knob(0.005, lo=0.0, hi=0.1, doc="1-sigma horizontal drift per distance travelled")
    start_sigma_m: float = knob(0.5, lo=0.0, hi=1000.0, doc="1-sigma of the start position")
    usbl_interval_s: float = knob(0.0, lo=0.0, hi=3600.0, doc="USBL fix interval; 0 disables")
    heave_pitch_crossflow: bool = knob(
        False,
        doc="hull: add heave/pitch cross-flow drag strips (MSS crossFlowDrag.m); off = Fossen's remus100.py",
    )
    crossflow_integration: str = knob(
        "fossen_strips",
        choices=("fossen_strips", "exact"),
        doc="hull cross-flow drag: Fossen's 21-station sum (L/20 strips) or the exact integral over the length",
    )
    current_kinematics: str = knob(
        "fossen_yaw_only",
        choices=("fossen_yaw_only", "full_attitude"),
        doc="current in the body frame: remus100.py's heading-only rotation (exact at zero roll/pitch) or the "
        "full attitude of a world-fixed current",
    )
    tick: str = knob(
        "compiled",
        choices=("compiled", "python"),
        doc="vehicle tick (controller, thrusters, Fossen forces, EKF predict): numba-compiled "
        "(auvsim/vehicle/compiled.py) or the Python reference it is tested against to 1e-9",
    )


@dataclass
class CameraConfig:
    """The downward camera: geometry, lighting quality and the sensor (exposure, noise, quantisation)."""

    width_px: int = knob(640, lo=16, hi=4096)
    height_px: int = knob(480, lo=16, hi=4096)
    fovy_deg: float = knob(46.0, lo=1.0, hi=170.0, doc="vertical field of view")
    fovx_deg: float = knob(60.0, lo=1.0, hi=170.0, doc="horizontal field of view")
    rate_hz: float = knob(1.0, lo=0.01, hi=60.0)
    znear_m: float = knob(0.05, lo=0.001, hi=10.0, doc="absolute near clip distance")
    zfar_m: float = knob(30.0, lo=0.1, hi=10000.0, doc="absolute far clip distance")
    msaa_samples: int = knob(0, lo=0, hi=16, doc="off-screen multisampling (0: fastest; the optics blur anyway)")
    segmentation: bool = knob(True, doc="also render the segmentation (labels); off saves one pass per frame")
    lamp_power_w: float = knob(
        10.0, lo=1e-3, hi=10000.0, doc="radiant (optical) flux of each vehicle lamp in W, spread over R, G, B"
    )
    lamp_shadows: str = knob(
        "none",
        choices=("none", "one", "all"),
        doc="lamps casting shadow maps: none, the forward lamp only, or every lamp (llvmpipe cost: see bench_perception)",
    )
    shadow_map_px: int = knob(
        512, lo=64, hi=8192, doc="shadow map size in pixels (MuJoCo's default 4096 is ~4x slower)"
    )
    exposure_min_s: float = knob(1e-4, lo=1e-6, hi=10.0, doc="auto-exposure: shortest exposure time")
    exposure_max_s: float = knob(0.02, lo=1e-6, hi=10.0, doc="auto-exposure: longest exposure (motion blur limit)")
    gain_max: float = knob(16.0, lo=1.0, hi=1000.0, doc="auto-exposure: largest analogue gain (16 = 24 dB)")
    ae_target: float = knob(
        0.4, lo=0.01, hi=1.0, doc="auto-exposure: mean green level aimed at, fraction of full scale"
    )
    full_well_e: float = knob(10000.0, lo=10.0, hi=1e7, doc="full-well capacity in electrons (full scale at gain 1)")
    read_noise_e: float = knob(2.5, lo=0.0, hi=1000.0, doc="read noise std in electrons (before gain)")
    quantum_efficiency: float = knob(0.6, lo=0.01, hi=1.0, doc="electrons per photon")
    pixel_pitch_um: float = knob(6.9, lo=0.5, hi=100.0, doc="effective pixel pitch of the simulated frame (binned)")
    f_number: float = knob(2.8, lo=0.5, hi=64.0, doc="lens aperture (f-number)")
    bit_depth: int = knob(8, choices=(8, 16), doc="output quantisation: 8-bit (uint8) or 16-bit (uint16)")
    vignetting: bool = knob(True, doc="cos^4 natural falloff of the lens")


@dataclass
class WaterConfig:
    """Water optics (inherent optical properties per Jerlov type), daylight, backscatter and marine snow."""

    jerlov: str = knob(
        "auto",
        choices=("auto", "I", "IA", "IB", "II", "III", "1C", "3C", "5C", "7C", "9C"),
        doc="water type; auto = oceanic II for deep routes, coastal 5C for shallow",
    )
    marine_snow: bool = knob(False)
    seed: int = knob(0, lo=0)
    marine_snow_per_frame: float = knob(30.0, lo=0.0, hi=10000.0, doc="mean lit particles in the field of view")
    marine_snow_diameter_mm: float = knob(1.0, lo=0.05, hi=50.0, doc="mean marine-snow particle diameter")
    phase_g: float = knob(
        0.924, lo=0.0, hi=0.99, doc="Henyey-Greenstein asymmetry of the scattering (0.924: Petzold average fit)"
    )
    daylight_surface_w_m2: float = knob(
        50.0, lo=0.0, hi=2000.0, doc="downwelling irradiance per colour band just below the surface (shallow routes)"
    )
    forward_scatter: bool = knob(True, doc="small-angle forward-scatter blur that grows with range and b")
    forward_scatter_max_deg: float = knob(
        10.0, lo=0.5, hi=45.0, doc="scattering angles up to this count as forward scatter (blur, not loss)"
    )
    backscatter_samples: int = knob(
        64, lo=4, hi=1024, doc="samples (geometric in range, 1 cm to zfar) of the single-scattering integral per ray"
    )
    grid_step_px: int = knob(16, lo=1, hi=64, doc="pixel step of the grid the smooth terms (lamps, backscatter) use")
    blur_sigma_px: float = knob(0.7, lo=0.0, hi=20.0, doc="lens blur (Gaussian sigma, pixels)")


@dataclass
class DetectorConfig:
    """Which detector feeds the mapper."""

    kind: str = knob(
        "oracle",
        doc="oracle, opencv, a plug-in package.module:Class, or a name registered in the auvsim.detectors "
        "entry-point group (interface: auvsim.perception.plugins)",
    )
    plugin_model: str = knob("", doc="plug-in detectors: path of the model file the plug-in loads ('' = none)")
    opencv_pipeline: str = knob(
        "ridge",
        choices=("ridge", "edge_pair"),
        doc="opencv: Hessian ridge + profile verification (both polarities), or the first dark edge-pair pipeline",
    )
    min_confidence: float = knob(0.5, lo=0.0, hi=1.0)
    pixel_sigma_px: float = knob(2.0, lo=0.0, hi=100.0, doc="pixel error of a detected line")
    temporal_gating: bool = knob(False)
    observation_spacing_m: float = knob(0.25, lo=0.01, hi=10.0, doc="spacing of the seabed points of one detection")
    oracle_exposure_threshold: float = knob(
        0.1,
        lo=0.0,
        hi=1.0,
        doc="oracle: a partly buried section counts as visible from this scene exposure (the render shows slivers down to ~0.1)",
    )
    oracle_min_visible_m: float = knob(
        0.0, lo=0.0, hi=10.0, doc="oracle: least exposed cable length in the footprint (0: any)"
    )
    image_scale: float = knob(0.5, lo=0.1, hi=1.0, doc="opencv: the image is resampled by this before processing")
    clahe_clip: float = knob(2.0, lo=0.1, hi=40.0, doc="opencv: CLAHE clip limit")
    canny_min_high: float = knob(20.0, lo=0.0, hi=1000.0, doc="opencv: floor on the Otsu-derived Canny high threshold")
    hough_votes: int = knob(25, lo=1, hi=10000, doc="opencv: accumulator votes of a Hough segment")
    min_line_frac: float = knob(
        0.2, lo=0.01, hi=1.0, doc="opencv: shortest Hough segment, fraction of the image height"
    )
    max_pair_angle_deg: float = knob(5.0, lo=0.1, hi=45.0, doc="opencv: the two edges of the cable are this parallel")
    width_tolerance: float = knob(
        0.6, lo=0.05, hi=5.0, doc="opencv: accepted edge separation, +/- fraction of the expected width"
    )
    min_contrast: float = knob(
        25.0, lo=0.0, hi=255.0, doc="opencv: the cable band is at least this much darker (grey levels)"
    )
    ridge_k_mad: float = knob(
        6.0, lo=0.5, hi=100.0, doc="opencv ridge: response threshold in robust sigmas (MAD) above its median"
    )
    ridge_min_contrast: float = knob(
        0.04, lo=0.0, hi=1.0, doc="opencv ridge: band darker/brighter than both sides by this fraction of the seabed"
    )
    ridge_min_support: float = knob(
        0.6, lo=0.0, hi=1.0, doc="opencv ridge: share of the line's length that must hold the contrast"
    )
    ridge_max_asymmetry: float = knob(
        1.0, lo=0.0, hi=100.0, doc="opencv ridge: largest brightness difference of the two sides, in band contrasts"
    )
    ridge_candidates: int = knob(6, lo=1, hi=200, doc="opencv ridge: longest Hough segments verified per polarity")
    ridge_along_widths: float = knob(
        2.0,
        lo=0.0,
        hi=20.0,
        doc="opencv ridge: along-line support of the oriented ridge filter and of each verification profile, "
        "Gaussian sigma in expected cable widths (0: the isotropic Hessian and single-sample profiles of before)",
    )
    ridge_orientations: int = knob(
        8, lo=4, hi=64, doc="opencv ridge: orientations of the oriented filter bank over 180 deg"
    )
    gate_angle_deg: float = knob(25.0, lo=0.1, hi=90.0, doc="temporal gating: largest heading change between frames")
    gate_lateral_m: float = knob(0.5, lo=0.01, hi=100.0, doc="temporal gating: largest lateral jump between frames")
    gate_frames: int = knob(3, lo=1, hi=1000, doc="temporal gating: frames after which an old track no longer gates")


@dataclass
class MapperConfig:
    """GraphSLAM cable mapper."""

    node_spacing_m: float = knob(1.0, lo=0.05, hi=50.0)
    robust_loss: str = knob("huber", choices=("none", "huber", "cauchy"))
    robust_k: float = knob(2.0, lo=0.1, hi=100.0, doc="robust kernel width in sigmas")
    factorization: str = knob(
        "auto",
        choices=("auto", "cholesky", "qr"),
        doc="ISAM2 elimination: auto = QR only where the graph is ill-conditioned (poses under 0.5 m apart, or a "
        "prior chain link under 2e-3 of the offset sigma), Cholesky otherwise (about 2x faster with tracker factors)",
    )
    tracker_robust_loss: str = knob(
        "cauchy",
        choices=("none", "huber", "cauchy"),
        doc="robust loss of cable-tracker factors (their errors are heavy-tailed near metal clutter)",
    )
    tracker_robust_k: float = knob(2.0, lo=0.1, hi=100.0, doc="tracker factors' robust kernel width in sigmas")
    growth_model: str = knob(
        "catenary",
        choices=("catenary", "heading", "catenary+heading"),
        doc="uncertainty growth away from observations (catenary.py): the friction catenary (paper), the "
        "heading cone, or their sum (switch, improved planner: a single observation does not fix the cable's "
        "direction, and the catenary alone re-closes the band to 0.1-3 m within 10-50 m)",
    )
    cable_type: str = knob(
        "sa27",
        choices=("sa27", "light20"),
        doc="named cable for the catenary term (submerged weight, residual bottom tension; catenary.py)",
    )
    submerged_weight_npm: float = knob(
        0.0, lo=0.0, hi=10000.0, doc="cable submerged weight per metre [N/m]; 0 = the cable_type's"
    )
    friction_coeff: float = knob(
        0.6, lo=0.01, hi=10.0, doc="seabed lateral friction coefficient (DNV-RP-F109: 0.6 sand, 0.2 clay)"
    )
    lay_tension_n: float = knob(
        -1.0, lo=-1.0, hi=1e7, doc="residual bottom tension [N]; -1 = the cable_type's, 0 = none (slack lay)"
    )
    detection_sigma_m: float = knob(0.05, lo=0.0, hi=100.0, doc="1-sigma of a detection on the seabed")
    heading_error_deg: float = knob(
        15.0, lo=0.0, hi=60.0, doc="3-sigma angle between the true cable and the map at an observed point"
    )
    nav_drift_frac: float = knob(
        0.005, lo=0.0, hi=0.5, doc="navigation drift 1-sigma per metre travelled (0.005 = 0.5 % of distance)"
    )
    pose_spacing_m: float = knob(
        1.0, lo=0.0, hi=100.0, doc="travel between graph vehicle poses; frames in between share one (0: one per frame)"
    )
    # Switches: behaviours the paper does not state. Defaults follow the paper (off); the improved
    # planner turns them on (KIND_DEFAULTS). Each doc says why the behaviour exists.
    shared_offset_frac: float = knob(
        0.0,
        lo=0.0,
        hi=0.999,
        doc="switch (0 = off, paper): fraction of the prior variance that is one survey offset shared by all "
        "nodes; exists because a survey error common to the route, averaged over independent node priors, "
        "makes the marginals over-confident",
    )
    gate_sigma: float = knob(
        0.0,
        lo=0.0,
        hi=1000.0,
        doc="switch (0 = off, paper): reject a detected point this many innovation sigmas off the map; "
        "exists for false detections of a real detector",
    )
    heading_from_data: bool = knob(
        False,
        doc="switch (off, paper): widen heading_error_deg to the cable/map heading disagreement observed along "
        "the route; exists because a prior displaced by tens of metres on a meander disagrees by 20-40 deg",
    )
    vehicle_relative_map: bool = knob(
        False,
        doc="switch (off, paper: the map's absolute mean and 3-sigma): report the mean where the vehicle's "
        "navigation will find the cable and the bound relative to its current estimate (detection + drift "
        "since the observation); exists because the absolute bound carries the whole dive's navigation error",
    )
    drift_rate_variable: bool = knob(
        False,
        doc="switch (off, paper: no pose-bias state): a shared navigation drift-rate variable in the pose chain; "
        "exists because dead-reckoning error grows like a heading/scale bias, not white noise",
    )
    nav_bias_states: str = knob(
        "off",
        choices=("off", "heading", "heading_dvl"),
        doc="switch (off, paper: no vehicle-bias states): the vehicle's heading bias [rad] (heading) and also its "
        "DVL scale factor (heading_dvl) as graph variables, constant per mission as the vehicle model draws them "
        "(vehicle/navigation.py); the dead-reckoned displacement between poses is corrected by them, so cable "
        "observations correct navigation (cable-aided navigation; supersedes drift_rate_variable's drift rate); "
        "exists because a constant heading bias rotates the whole dead-reckoned track, which a drift rate per "
        "metre travelled only matches on a straight track",
    )
    nav_heading_share: float = knob(
        0.5,
        lo=0.0,
        hi=1.0,
        doc="with nav_bias_states: share of the nav_drift_frac variance the bias priors give the heading bias "
        "(prior 1-sigma nav_drift_frac * sqrt(share) rad), the rest the DVL scale factor (models/auv.json: 0.5)",
    )
    prior_registration: str = knob(
        "auto",
        choices=("auto", "pinned", "rigid"),
        doc="switch (pinned, the paper: the prior's stations are the correspondence, its error a lateral offset "
        "and a local error): rigid = the prior's along shift and rotation are shared graph variables beside its "
        "lateral offset (a survey misregistered as a whole: along 1-sigma prior_along_sigma_frac x the prior's "
        "lateral 1-sigma, rotation the prior's stated 1-sigma), the local error then its shape error only; "
        "auto = rigid with nav_bias_states, pinned without; exists because a displaced, rotated prior is shifted "
        "along (rotation x lateral offset: up to 1.8 m on path 3 high) and rotated (+-26 mrad), and the pinned "
        "model reads both as the vehicle's heading bias with false certainty (experiments/results/nav-bias)",
    )
    prior_along_sigma_frac: float = knob(
        1.0,
        lo=1e-6,
        hi=100.0,
        doc="with prior_registration rigid: the along shift's prior 1-sigma as a fraction of the prior's median "
        "lateral 1-sigma (1 = an isotropic survey position error)",
    )
    prior_rotation_sigma_frac: float = knob(
        0.0,
        lo=0.0,
        hi=100.0,
        doc="with prior_registration rigid, for a prior that states no rotation error: the rotation's prior "
        "1-sigma [rad] as this fraction of (median lateral 1-sigma / half the prior's along length), i.e. a "
        "rotation moving the ends by that many sigmas; 0 = none beyond the prior's stated local error (which "
        "then already holds it)",
    )
    correlated_prior: bool = knob(
        True,
        doc="switch (on, our reading of the paper, whose Figs. 3-4 show one observation moving the whole prior "
        "path onto the cable; off = the literal reading, independent node priors joined by catenary edges over "
        "one spacing, which counts the prior N times: sigma/sqrt(N) = 1.5-2.6 m instead of U/3 = 25.8 m on the "
        "deep routes, so the first map misses its own first observation in 34 of 43 deep runs): an "
        "Ornstein-Uhlenbeck prior on the local error with the prior's correlation length",
    )
    prior_correlation_m: float = knob(
        100.0,
        lo=1.0,
        hi=1e5,
        doc="with correlated_prior: along-route correlation length of the prior's local (non-shared) error",
    )
    prior_error_model: str = knob(
        "prior_map",
        choices=("config", "prior_map"),
        doc="switch (prior_map, our reading of the paper, see correlated_prior): the offset sigma, local sigma "
        "and correlation length the prior map states for itself (auvsim/routes/prior.py); config = the prior's error split "
        "by shared_offset_frac and correlated over prior_correlation_m; exists because a split that does not "
        "match how the prior was made makes the band over-confident (as_laid at 15 m depth: unresolved "
        "meander of 1-1.3 m RMS)",
    )


@dataclass
class PlannerConfig:
    """Search and tracking planner; every constant the paper leaves open is a named knob here."""

    kind: str = knob(
        "paper",
        choices=("paper", "improved"),
        doc="planner; 'improved' also moves the knobs left at the paper's defaults to its own (KIND_DEFAULTS)",
    )
    max_search_angle_deg: float = knob(70.0, lo=1.0, hi=89.0, doc="cap on delta_alpha (paper: 70 deg)")
    full_angle_bound_m: float = knob(
        0.0,
        lo=0.0,
        hi=1000.0,
        doc="3-sigma bound at which delta_alpha reaches the cap (linear below it; the paper leaves the scale "
        "open); 0 = auto: full_angle_u_frac x the route's initial uncertainty U (our reading: the full angle "
        "where the map is as uncertain as the prior)",
    )
    full_angle_u_frac: float = knob(
        1.0, lo=0.01, hi=100.0, doc="auto scale (full_angle_bound_m = 0): this fraction of U"
    )
    # Switches: behaviours the paper does not state. Defaults follow the paper; the improved planner
    # turns them on (KIND_DEFAULTS). Each doc says why the behaviour exists.
    min_search_angle_deg: float = knob(
        0.0,
        lo=0.0,
        hi=89.0,
        doc="switch (0 = off, paper): floor on delta_alpha; exists because a tiny bound near observations "
        "makes the linear angle a leg almost parallel to the cable",
    )
    leg_steepening: bool = knob(
        False,
        doc="switch (off, paper): steepen a leg in angle_step_deg steps up to the cap until it reaches the "
        "opposite boundary; exists because a shallow leg never meets a bound that widens ahead as fast",
    )
    angle_step_deg: float = knob(5.0, lo=0.1, hi=45.0, doc="with leg_steepening: the steepening step")
    leg_reach_factor: float = knob(
        0.0,
        lo=0.0,
        hi=100.0,
        doc="switch (0 = off, paper: a leg runs until it meets the boundary or passes the route's end): a leg "
        "must meet the opposite boundary within this many cap-angle band crossings, else it ends there; "
        "exists so that a leg that cannot reach the boundary does not run along the whole route",
    )
    reverse_search: bool = knob(
        True,
        doc="switch (on, although the paper does not state it: without it the paper's method did not find the "
        "cable at all in 2 of 9 deep-route runs of the ablation, experiments/results/ablation-paper): search "
        "back towards the start if the far end is reached before any detection; exists because the first "
        "pass can miss a cable that is buried where the legs cross it",
    )
    return_target: str = knob(
        "nearest_prior",
        choices=("nearest_prior", "nearest_posterior", "posterior_ahead"),
        doc="switch: where a vehicle outside the bound is sent; nearest_prior = the nearest prior cable "
        "point (paper Sec. III), nearest_posterior = the nearest posterior-mean point (Sec. II-C 'nearest "
        "known cable point'), posterior_ahead = the nearest posterior-mean point not behind the vehicle "
        "(ours: a displaced prior lies far from the cable once it is found)",
    )
    leg_end_tolerance_m: float = knob(0.3, lo=0.0, hi=50.0, doc="a leg ends this close to its boundary point")
    outside_margin_m: float = knob(1.0, lo=0.0, hi=100.0, doc="how far past the bound counts as outside it")
    track_lookahead_m: float = knob(4.0, lo=0.5, hi=50.0, doc="tracking target distance ahead along the detected line")
    track_hold_frames: int = knob(2, lo=0, hi=100, doc="frames without detection before tracking hands over to search")
    end_margin_m: float = knob(2.0, lo=0.0, hi=100.0, doc="mission ends this far past the prior's far end (along)")
    return_pass: bool = knob(False, doc="after the far end, return along the posterior to observe missed sections")
    # improved planner only
    weave_sigma_factor: float = knob(
        3.0, lo=0.1, hi=3.0, doc="improved: weave half-width in vehicle-relative sigmas (3 = the envelope bound)"
    )
    widen_after_m: float = knob(
        25.0,
        lo=1.0,
        hi=1000.0,
        doc="improved: along distance without detection before widening to the full (absolute 3-sigma) bound",
    )
    backtrack_min_gap_m: float = knob(
        1.5, lo=0.0, hi=100.0, doc="improved: re-find this far past the frontier triggers a backtrack"
    )
    extrapolate_m: float = knob(
        8.0,
        lo=0.0,
        hi=500.0,
        doc="improved: along distance over which the frontier slope fades into the posterior mean",
    )
    bearing_chord_m: float = knob(
        15.0, lo=0.1, hi=500.0, doc="improved: shortest chord of the mean that sets a leg's bearing"
    )
    tracker_fit_m: float = knob(
        3.0,
        lo=0.0,
        hi=50.0,
        doc="improved, with a cable tracker: along window [m] of the latest cable points (tracker records and "
        "camera lines, navigation frame) whose fitted curve gives the tracking line's point and bearing on a "
        "tracker contact; 0 = off: the tracker's point with the map's bearing, which through a buried bend left "
        "the vehicle lookahead x tan(bearing error) off the cable (1-2 m, outside the camera's swath)",
    )
    backtrack_to_start: bool = knob(
        True,
        doc="improved: after the first detection more than backtrack_min_gap_m past the route start, track and "
        "search back to the start before going on (exists because the cable before a late first find is "
        "otherwise never seen: deep-route coverage of all exposed cable was 36-83 % with eq. 3 at 95-100 %)",
    )


@dataclass
class TrackerConfig:
    """Electromagnetic cable tracker (TSS 350 class; auvsim.sensors.cable_tracker cites the manual's tables)."""

    use: str = knob(
        "off",
        choices=("off", "both", "tracker_only"),
        doc="off: camera only (the paper); both: tracker records are mapper factors beside the camera's and "
        "guide tracking through burial; tracker_only: the mapper and planner get tracker records only (the "
        "camera still images the seabed for scoring)",
    )
    rate_hz: float = knob(
        4.0,
        lo=0.1,
        hi=100.0,
        doc="record rate (TSS 350 manual Sec. 8.4: 1 or 4 per second); a whole number "
        "of control ticks and at least the camera rate",
    )
    max_vertical_m: float = knob(
        5.0, lo=0.1, hi=5.0, doc="largest vertical range below the coil array that gives a record (manual: 1-5 m)"
    )
    max_lateral_m: float = knob(
        8.0, lo=0.1, hi=8.0, doc="largest lateral offset that gives a record (manual trials: +-8 m)"
    )
    mount_below_m: float = knob(
        0.1, lo=0.0, hi=2.0, doc="coil array centre below the vehicle origin (belly mount; REMUS 100 hull 0.19 m)"
    )
    noise_scale: float = knob(
        1.0, lo=0.01, hi=100.0, doc="multiplies the 1-sigma reading scatter derived from the manual's tables"
    )
    dropout_prob: float = knob(0.0, lo=0.0, hi=1.0, doc="probability that any record is lost (telemetry, noise)")
    metal_dropout_radius_m: float = knob(
        2.0,
        lo=0.0,
        hi=50.0,
        doc="records within this horizontal distance of chain, pipe or disused cable may drop out (assumption: "
        "the manual's +-2 m quality envelope; no published value)",
    )
    metal_dropout_prob: float = knob(
        0.5, lo=0.0, hi=1.0, doc="drop-out probability near such metal (assumption; sweep it)"
    )
    guide_planner: bool = knob(
        True, doc="with use != off: a tracker contact keeps the planner tracking where the camera sees nothing"
    )
    seed: int = knob(0, lo=0, doc="tracker noise stream (mixed with run.seed and the trial)")


@dataclass
class RunConfig:
    """Mission execution."""

    seed: int = knob(0, lo=0)
    time_limit_s: float = knob(0.0, lo=0.0, hi=1e7, doc="0 = derived from the route length")
    physics_dt_s: float = knob(0.01, lo=1e-4, hi=0.1)
    control_hz: float = knob(10.0, lo=0.1, hi=1000.0)
    nav_hz: float = knob(10.0, lo=0.1, hi=1000.0)
    out_dir: str = knob("runs", doc="parent folder of run folders")
    video: bool = knob(False)
    figures: bool = knob(
        True,
        doc="write the run folder's figures (fig_first/last_observation.png, 1-2 s a run); experiment sweeps "
        "turn it off unless --run-figures",
    )
    mcap: bool = knob(False, doc="also write mission.mcap (ROS 2 messages for Foxglove / ros2 bag) in the run folder")
    mcap_posterior_period_s: float = knob(10.0, lo=1.0, hi=1e6, doc="simulated seconds between posterior messages")
    mcap_jpeg_quality: int = knob(85, lo=1, hi=100, doc="JPEG quality of the camera images in the MCAP file")


@dataclass
class Config:
    """Every knob of a mission, by section."""

    route: RouteConfig = field(default_factory=RouteConfig)
    displacement: DisplacementConfig = field(default_factory=DisplacementConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    water: WaterConfig = field(default_factory=WaterConfig)
    detector: DetectorConfig = field(default_factory=DetectorConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    mapper: MapperConfig = field(default_factory=MapperConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    run: RunConfig = field(default_factory=RunConfig)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


# Knobs whose default depends on planner.kind. The dataclass defaults are the paper planner's (the
# paper as stated, with the scale it leaves open read as full_angle_bound_m = auto); the improved
# planner keeps every departure on. Setting planner.kind moves each of these knobs that is still at
# the old kind's default to the new kind's; a value set explicitly stays.
KIND_DEFAULTS: dict[str, dict[str, Any]] = {
    "paper": {},
    "improved": {
        "planner.full_angle_bound_m": 2.0,
        "planner.min_search_angle_deg": 10.0,
        "planner.leg_steepening": True,
        "planner.leg_reach_factor": 3.0,
        "planner.reverse_search": True,
        "planner.return_target": "posterior_ahead",
        "mapper.shared_offset_frac": 0.95,
        "mapper.gate_sigma": 5.0,
        "mapper.heading_from_data": True,
        "mapper.growth_model": "catenary+heading",
        "mapper.vehicle_relative_map": True,
        "mapper.drift_rate_variable": True,
        "mapper.correlated_prior": True,
        "mapper.prior_error_model": "prior_map",
    },
}


def kind_default(kind: str, key: str) -> Any:
    """The default of `section.key` for planner kind `kind`."""
    if key in KIND_DEFAULTS.get(kind, {}):
        return KIND_DEFAULTS[kind][key]
    sec, name = key.split(".")
    section_cls = type(getattr(Config(), sec))
    return getattr(section_cls(), name)


def set_planner_kind(cfg: Config, kind: str) -> Config:
    """Set planner.kind, moving the kind-dependent knobs still at the old kind's default to the new one's."""
    old = cfg.planner.kind
    if kind != old and kind in KIND_DEFAULTS and old in KIND_DEFAULTS:
        for key in sorted(set(KIND_DEFAULTS[old]) | set(KIND_DEFAULTS[kind])):
            sec, name = key.split(".")
            section = getattr(cfg, sec)
            if getattr(section, name) == kind_default(old, key):
                setattr(section, name, kind_default(kind, key))
    cfg.planner.kind = kind
    return cfg
