"""Data: readers for KITTI raw (:mod:`.kitti`), KITTI odometry (:mod:`.odometry`), Cityscapes
(:mod:`.cityscapes`), split files (:mod:`.splits`), the snippet dataset (:mod:`.dataset`) and the
synthetic miniature dataset (:mod:`.synthetic`).

Submodules are imported on demand (``from ganvo_lite.data import kitti``) so that importing this
package stays cheap.
"""
