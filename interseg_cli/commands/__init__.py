"""interseg_cli.commands"""
