"""What rosbag2's MCAP plugin (Jazzy) needs of an .mcap file, checked independently of crane_sim.

`strict_decode` reads a `rosbag2` record's `serialized_metadata` the way
rosbag2_storage_mcap's read_metadata() does: YAML::convert<rosbag2_storage::BagMetadata>::decode
of the document ROOT, version 9 (rosbag2_storage/yaml.hpp and qos.cpp): every field it reads,
with the YAML type it converts to. Nothing here imports crane_sim.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from mcap.reader import make_reader

ROOT_KEYS = ['version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
             'topics_with_message_count', 'compression_format', 'compression_mode',
             'relative_file_paths', 'files', 'custom_data', 'ros_distro']
QOS_KEYS = ['history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions']
# rmw_qos_*_policy_from_str accepts these (rmw/qos_string_conversions.c).
POLICIES = {
    'history': {'system_default', 'keep_last', 'keep_all', 'unknown'},
    'reliability': {'system_default', 'reliable', 'best_effort', 'unknown', 'best_available'},
    'durability': {'system_default', 'transient_local', 'volatile', 'unknown',
                   'best_available'},
    'liveliness': {'system_default', 'automatic', 'manual_by_topic', 'unknown',
                   'best_available'},
}


class NotConformant(AssertionError):
    """The record is not what rosbag2's plugin decodes."""


def _need(cond: bool, what: str) -> None:
    if not cond:
        raise NotConformant(what)


def _uint(value: Any, what: str) -> int:
    _need(type(value) is int and value >= 0, f'{what} = {value!r}: not an unsigned integer')
    return value


def _str(value: Any, what: str) -> str:
    _need(isinstance(value, str), f'{what} = {value!r}: not a string scalar')
    return value


def _map(value: Any, keys: list[str], what: str) -> dict[str, Any]:
    _need(isinstance(value, dict), f'{what}: not a mapping')
    missing = [k for k in keys if k not in value]
    _need(not missing, f'{what} lacks {missing}')
    return value


def _ns(value: Any, key: str, what: str) -> None:
    _uint(_map(value, [key], what)[key], f'{what}.{key}')


def _rmw_time(value: Any, what: str) -> None:
    node = _map(value, ['sec', 'nsec'], what)
    _uint(node['sec'], f'{what}.sec')
    _uint(node['nsec'], f'{what}.nsec')


def check_qos(value: Any, what: str) -> None:
    """One offered QoS profile in the version-9 form (policies as strings)."""
    node = _map(value, QOS_KEYS, what)
    for policy, allowed in POLICIES.items():
        _need(node[policy] in allowed, f'{what}.{policy} = {node[policy]!r}')
    _uint(node['depth'], f'{what}.depth')
    for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
        _rmw_time(node[key], f'{what}.{key}')
    _need(type(node['avoid_ros_namespace_conventions']) is bool,
          f'{what}.avoid_ros_namespace_conventions: not a bool')


def no_aliases(text: str, what: str) -> None:
    """No anchor and no alias anywhere in a YAML text."""
    for event in yaml.parse(text, Loader=yaml.SafeLoader):
        anchor = getattr(event, 'anchor', None)
        _need(not isinstance(event, yaml.AliasEvent), f'{what}: alias *{anchor}')
        _need(anchor is None, f'{what}: anchor &{anchor}')


def strict_decode(text: str) -> dict[str, Any]:
    """The record decoded as the plugin does (version 9), or NotConformant saying why."""
    no_aliases(text, 'serialized_metadata')
    doc = yaml.safe_load(text)
    root = _map(doc, ROOT_KEYS, 'record root')
    _need(list(root) == ROOT_KEYS, f"root keys {list(root)}: not exactly rosbag2's")
    _need(root['version'] == 9 and type(root['version']) is int, 'version is not 9')
    _str(root['storage_identifier'], 'storage_identifier')
    _ns(root['duration'], 'nanoseconds', 'duration')
    _ns(root['starting_time'], 'nanoseconds_since_epoch', 'starting_time')
    _uint(root['message_count'], 'message_count')
    topics = root['topics_with_message_count']
    _need(isinstance(topics, list), 'topics_with_message_count: not a sequence')
    for i, info in enumerate(topics):
        where = f'topics_with_message_count[{i}]'
        _map(info, ['topic_metadata', 'message_count'], where)
        _uint(info['message_count'], f'{where}.message_count')
        meta = _map(info['topic_metadata'], ['name', 'type', 'serialization_format',
                                             'offered_qos_profiles', 'type_description_hash'],
                    f'{where}.topic_metadata')
        for key in ('name', 'type', 'serialization_format', 'type_description_hash'):
            _str(meta[key], f'{where}.{key}')
        profiles = meta['offered_qos_profiles']
        _need(isinstance(profiles, list), f'{where}.offered_qos_profiles: not a sequence')
        for k, qos in enumerate(profiles):
            check_qos(qos, f'{where}.offered_qos_profiles[{k}]')
    _str(root['compression_format'], 'compression_format')
    _str(root['compression_mode'], 'compression_mode')
    paths = root['relative_file_paths']
    _need(isinstance(paths, list), 'relative_file_paths: not a sequence')
    for path in paths:
        _str(path, 'relative_file_paths[]')
    _need(isinstance(root['files'], list), 'files: not a sequence')
    for i, info in enumerate(root['files']):
        where = f'files[{i}]'
        _map(info, ['path', 'starting_time', 'duration', 'message_count'], where)
        _str(info['path'], f'{where}.path')
        _ns(info['starting_time'], 'nanoseconds_since_epoch', f'{where}.starting_time')
        _ns(info['duration'], 'nanoseconds', f'{where}.duration')
        _uint(info['message_count'], f'{where}.message_count')
    custom = root['custom_data']
    _need(custom is None or isinstance(custom, dict), 'custom_data: not a mapping')
    for key, value in (custom or {}).items():
        _str(key, 'custom_data key')
        _str(value, f'custom_data[{key}]')
    _str(root['ros_distro'], 'ros_distro')
    return root


def read_file(path: Path) -> dict[str, Any]:
    """What the plugin reads from one .mcap file: the last rosbag2 record (strictly decoded),
    and the summary parts it needs (statistics, channels with QoS and type hash, schemas)."""
    with path.open('rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        _need(summary is not None and summary.statistics is not None, f'{path}: no statistics')
        records = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
        _need(bool(records), f'{path}: no rosbag2 metadata record')
        text = records[-1].metadata.get('serialized_metadata', '')
        root = strict_decode(text)
        counts: dict[str, int] = {}
        for cid, channel in summary.channels.items():
            _need(channel.schema_id in summary.schemas, f'{channel.topic}: no schema')
            qos = channel.metadata.get('offered_qos_profiles', '')
            profiles = yaml.safe_load(qos) if qos else []
            _need(isinstance(profiles, list), f'{channel.topic}: QoS entry not a sequence')
            for k, profile in enumerate(profiles):
                check_qos(profile, f'{channel.topic} channel QoS[{k}]')
            _str(channel.metadata.get('topic_type_hash'), f'{channel.topic} topic_type_hash')
            counts[channel.topic] = counts.get(channel.topic, 0) + \
                summary.statistics.channel_message_counts.get(cid, 0)
        return {'record': root, 'topic_counts': counts,
                'message_count': summary.statistics.message_count}


def check_bag(folder: Path) -> int:
    """Check every file of a bag against metadata.yaml; returns the number of files.

    The last file's record equals metadata.yaml's mapping, field by field. An earlier file's
    record describes the bag up to that file: the same fields, files and paths up to it, the
    topics seen so far with the messages so far (counted from the files' statistics).
    """
    text = (folder / 'metadata.yaml').read_text()
    no_aliases(text, 'metadata.yaml')
    outer = yaml.safe_load(text)
    _need(list(outer) == ['rosbag2_bagfile_information'], 'metadata.yaml root')
    meta = outer['rosbag2_bagfile_information']
    strict_decode(yaml.safe_dump(meta, sort_keys=False))
    files = meta['relative_file_paths']
    _need([f['path'] for f in meta['files']] == files, 'files and relative_file_paths differ')
    seen: dict[str, int] = {}
    for i, name in enumerate(files):
        _need(Path(name).name == name, f'{name}: not a file inside the bag')
        found = read_file(folder / name)
        record = found['record']
        for topic, count in found['topic_counts'].items():
            seen[topic] = seen.get(topic, 0) + count
        if i == len(files) - 1:
            for key in ROOT_KEYS:
                _need(record[key] == meta[key], f'{name}: record {key} = {record[key]!r} '
                      f'but metadata.yaml has {meta[key]!r}')
            continue
        for key in ('version', 'storage_identifier', 'compression_format', 'compression_mode',
                    'ros_distro'):
            _need(record[key] == meta[key], f'{name}: record {key} differs')
        _need(record['files'] == meta['files'][:i + 1], f'{name}: record files differ')
        _need(record['relative_file_paths'] == files[:i + 1], f'{name}: record paths differ')
        _need(record['message_count'] == sum(f['message_count'] for f in record['files']),
              f'{name}: record message_count differs')
        by_topic = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
        for info in record['topics_with_message_count']:
            name_ = info['topic_metadata']['name']
            _need(info['topic_metadata'] == by_topic[name_]['topic_metadata'],
                  f'{name}: topic {name_} differs')
            _need(info['message_count'] == seen[name_], f'{name}: {name_} count so far')
    totals = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    _need(totals == {t: seen.get(t, 0) for t in totals}, 'topic counts differ from the files')
    return len(files)
