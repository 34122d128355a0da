#!/usr/bin/env python3
"""A small looping GIF of a video (for the README's media): scaled, the last frame held.

    python scripts/gif_from_video.py IN.mp4 OUT.gif [--scale 0.6] [--fps 5] [--hold 2.0]

OpenCV reads the video, Pillow (a matplotlib dependency) writes the GIF with one adaptive
palette for all frames.
"""
import argparse
import sys

import cv2
from PIL import Image


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('video')
    parser.add_argument('gif')
    parser.add_argument('--scale', type=float, default=0.6, help='size factor (default 0.6)')
    parser.add_argument('--fps', type=float, default=5.0, help='GIF frames per second')
    parser.add_argument('--hold', type=float, default=2.0, help='s the last frame stays')
    args = parser.parse_args()
    capture = cv2.VideoCapture(args.video)
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        h, w = frame.shape[:2]
        frame = cv2.resize(frame, (int(w * args.scale), int(h * args.scale)),
                           interpolation=cv2.INTER_AREA)
        frames.append(Image.fromarray(frame[:, :, ::-1]))
    if not frames:
        print(f'gif_from_video: no frame in {args.video}', file=sys.stderr)
        return 1
    palette = frames[len(frames) // 2].quantize(colors=128)
    frames = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    step = int(1000 / args.fps)
    durations = [step] * (len(frames) - 1) + [int(1000 * args.hold)]
    frames[0].save(args.gif, save_all=True, append_images=frames[1:], duration=durations,
                   loop=0, optimize=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
