"""cr_bag: rosbag2-compatible MCAP bags without rosbag2, and the nodes and tool that use them.

Modules by role, all free of rclpy but the two nodes: ``schema`` (format constants, errors,
option types, message definitions, QoS, CDR stamps), ``writer`` (SequentialWriter),
``reader`` (SequentialReader, the chunk-by-chunk walk), ``reindex`` (Reindexer), ``info``
(BagInfo, metadata.yaml, ``ros2 bag info``'s layout), ``analysis`` (the results of bags),
``render`` (trial videos and pictures); ``recorder_node`` and ``replay_node``; ``cli`` (the
``cr_bag`` command).

The package exports rosbag2_py's names, so that code written against rosbag2_py runs on these
bags as ``import cr_bag as rosbag2_py``.
"""
from cr_bag.info import TopicInformation
from cr_bag.reader import SequentialReader
from cr_bag.reindex import Reindexer
from cr_bag.schema import ConverterOptions, StorageFilter, StorageOptions, TopicMetadata
from cr_bag.writer import SequentialWriter

__all__ = ['ConverterOptions', 'Reindexer', 'SequentialReader', 'SequentialWriter',
           'StorageFilter', 'StorageOptions', 'TopicInformation', 'TopicMetadata']
