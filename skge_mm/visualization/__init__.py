"""Visualisation backends and pictures.

Names are imported from their modules on first use
(:mod:`skge_mm.utils.lazy_exports`).
"""
from skge_mm.utils.lazy_exports import lazy_exports

__getattr__, __all__ = lazy_exports(__name__, {
    '.drive_frames': [
        'NOTE_S', 'FrameLayers', 'draw_waypoints', 'drive_frame',
        'model_panels', 'outlined_text', 'prediction_layers'],
    '.drive_reading': [
        'DRIVE_FILE', 'FORMAT_VERSION', 'IMAGE_FORMATS', 'SUMMARY_FILE',
        'TICKS_DIR', 'DriveFormatError', 'decode_image', 'iter_ticks',
        'list_drives', 'read_drive', 'read_tick', 'tick_files', 'tick_layout',
        'tick_step'],
    '.drive_video': [
        'TICK_S', 'render_drive'],
    '.driving_panel': [
        'draw_driving_panel', 'save_png', 'stamp_warnings'],
    '.ego_projection': [
        'X13_FRONT_CAMERA', 'FrontCameraRig', 'ego_to_bev', 'project_to_crop'],
    '.optional_tensorboard': [
        'OptionalTensorboardVisBackend'],
    '.prediction_panel': [
        'panel_file_name', 'prediction_bev', 'sdc_of'],
    '.seg_colors': [
        'colorize_bev', 'colorize_scores', 'colorize_tags'],
    '.training_curves': [
        'collect_curves', 'default_groups', 'find_scalars_file', 'plot_curves',
        'read_scalars'],
    '.video_writer': [
        'VideoSink'],
})
