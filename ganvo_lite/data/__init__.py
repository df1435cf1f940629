"""Data: from files on disk to snippet tensors.

Readers of the dataset layouts::

    calib.py        "key: numbers" calibration text, shared by the KITTI raw and odometry readers
    rotation.py     numpy Rx / Ry / Rz and friends (file formats, the renderer)
    sequence.py     FrameSequence: what a raw drive and an odometry sequence share (frames, K, image size)
    kitti.py        KITTI raw: calibration, OXTS poses, LiDAR, depth PNGs, RawDrive
    odometry.py     KITTI odometry: calib.txt, poses, times, OdometrySequence (colour or grey camera)
    cityscapes.py   Cityscapes video frames and camera files
    splits.py       Eigen / SfMLearner split files

Datasets::

    dataset.py      SnippetDataset (N-frame snippets with K, from the readers above)
    prepared.py     PreparedSnippetDataset and the readers of a folder written by ganvo_lite.prepare

The miniature dataset is rendered by :mod:`ganvo_lite.mini` (written in these layouts, read with these readers).
Data flows one way: readers -> datasets; nothing here imports training, models or the renderer.

Submodules are imported on demand (``from ganvo_lite.data import kitti``) so that importing this
package stays cheap.
"""
