"""The 23 CARLA 0.9.10 semantic classes x13 predicts, and its palette (RGB)."""

#: class names by tag id 0..22 (docs/data.md#input-normalisation); tags
#: 23..27 are extra ids the recorder writes (traffic-light red/yellow/green =
#: 23/24/25, stop sign 26, stop line 27) and map back to TrafficLight 18,
#: TrafficSign 12, RoadLines 6.
CARLA_CLASSES = (
    'None', 'Building', 'Fences', 'Other', 'Pedestrian', 'Pole', 'RoadLines',
    'Road', 'Sidewalk', 'Vegetation', 'Vehicle', 'Wall', 'TrafficSign', 'Sky',
    'Ground', 'Bridge', 'RailTrack', 'GuardRail', 'TrafficLight', 'Static',
    'Dynamic', 'Water', 'Terrain')

NUM_SEG_CLASSES = len(CARLA_CLASSES)

#: CARLA's own colours for these tags, RGB order (used for pictures only)
CARLA_PALETTE = (
    (0, 0, 0), (70, 70, 70), (100, 40, 40), (55, 90, 80), (220, 20, 60),
    (153, 153, 153), (157, 234, 50), (128, 64, 128), (244, 35, 232),
    (107, 142, 35), (0, 0, 142), (102, 102, 156), (220, 220, 0),
    (70, 130, 180), (81, 0, 81), (150, 100, 100), (230, 150, 140),
    (180, 165, 180), (250, 170, 30), (110, 190, 160), (170, 120, 50),
    (45, 60, 150), (145, 170, 100))

#: extra recorder tags and the base tag each one refines
EXTRA_TAG_BASE = {23: 18, 24: 18, 25: 18, 26: 12, 27: 6}

#: the highest tag a seg file may hold (the class table is 0..27); any
#: other value is bad data (docs/data.md#bad-data)
MAX_SEG_TAG = max(EXTRA_TAG_BASE)
